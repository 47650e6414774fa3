"""The physics world is built from the project's own sources: the URDF's joints, the glovebox TOML, the
catalog's objects with their mass and friction; and the hand is underactuated (the distal phalanges wrap)."""

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from msgs.errors import GloveboxError
from robots.catalog import default_catalog
from robots.glovebox import GloveboxConfig
from robots.physics.hand_control import HandCloser
from robots.physics.materials import load_object_physics, validate_physics
from robots.physics.mjcf_world import PlacedObject, build_world
from robots.physics.robotiq_hand import FINGERS, active_fingers, tendon_full_rad
from robots.robot_model import URDF_FILE, fk_tcp, joint_limits


@pytest.fixture(scope="module")
def catalog_world():
    objects = [PlacedObject(catalog_name=o.name, x=0.25 + 0.2 * (k % 3), y=-0.4 + 0.25 * (k // 3))
               for k, o in enumerate(default_catalog())]
    return build_world(objects)


def test_arm_joints_are_the_urdf_joints(catalog_world):
    m = catalog_world.model
    urdf = ET.parse(URDF_FILE).getroot()
    revolute = [j for j in urdf.findall("joint") if j.get("type") == "revolute"]
    assert len(revolute) == 7
    for j in revolute:
        jid = m.joint(j.get("name")).id
        assert m.jnt_type[jid] == mujoco.mjtJoint.mjJNT_HINGE
        axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
        np.testing.assert_allclose(m.jnt_axis[jid], axis / np.linalg.norm(axis), atol=1e-9)
        lim = j.find("limit")
        np.testing.assert_allclose(m.jnt_range[jid], [float(lim.get("lower")), float(lim.get("upper"))])
        act = m.actuator(f"servo_{j.get('name')}").id
        assert m.actuator_forcerange[act][1] == pytest.approx(float(lim.get("effort")))


def test_tcp_site_matches_the_project_fk(catalog_world):
    lo, hi = joint_limits()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(lo, hi)
        catalog_world.set_arm(q)
        p, rot = catalog_world.tcp_pose()
        p_ref, quat = fk_tcp(q)
        np.testing.assert_allclose(p, p_ref, atol=1e-9)
        from robots.geometry import rotation_from_quaternion

        np.testing.assert_allclose(rot, rotation_from_quaternion(quat), atol=1e-9)


def test_glovebox_walls_are_the_toml_boxes(catalog_world):
    m = catalog_world.model
    for box in GloveboxConfig.load().boxes():
        g = m.geom(box.name)
        np.testing.assert_allclose(g.size, np.array(box.size) / 2, atol=1e-12)
        np.testing.assert_allclose(catalog_world.data.geom_xpos[g.id], box.center, atol=1e-12)


def test_objects_have_catalog_sizes_masses_and_friction(catalog_world):
    m, d = catalog_world.model, catalog_world.data
    physics = load_object_physics()
    assert set(physics) == set(default_catalog().names)
    for o in catalog_world.objects:
        entry = default_catalog().get(o.catalog_name)
        b = catalog_world.object_body[o.body]
        assert m.body_mass[b] == pytest.approx(physics[o.catalog_name].mass_kg)
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b]
        assert all(m.geom_friction[g][0] == pytest.approx(physics[o.catalog_name].friction) for g in geoms)
        # extent of the solids in the object frame (objects stand at yaw 0): top and x / y half extents of the
        # catalog entry, from each geom's bounding box (a ring of boxes reaches a little past the round solid)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = np.concatenate([d.geom_xpos[g] + (m.geom_aabb[g][:3] + corners * m.geom_aabb[g][3:])
                              @ d.geom_xmat[g].reshape(3, 3).T - d.xpos[b] for g in geoms])
        want = np.zeros(3)
        for p in entry.parts:
            if p.shape == "box":
                ext = np.abs(p.center) + np.array(p.size) / 2
            elif p.shape == "hcylinder":
                ext = np.abs(p.center) + np.array([p.length / 2, p.radius, p.radius])
            else:
                ext = np.array([p.radius, p.radius, p.z0 + p.height])
            want = np.maximum(want, ext)
        got = np.array([np.abs(pts[:, 0]).max(), np.abs(pts[:, 1]).max(), pts[:, 2].max()])
        np.testing.assert_allclose(got, want, rtol=0.05, atol=0.003, err_msg=o.body)


def test_overrides_and_bad_values():
    w = build_world([PlacedObject(catalog_name="small_can", x=0.4, y=0.0, mass_kg=3.0, friction=0.02)])
    b = w.object_body["small_can"]
    assert w.model.body_mass[b] == pytest.approx(3.0)
    assert w.model.geom_friction[w.model.body_geomadr[b]][0] == pytest.approx(0.02)
    for mass, mu in ((0.0, 0.5), (math.nan, 0.5), (1.0, -0.1), (1.0, math.inf)):
        with pytest.raises(GloveboxError):
            validate_physics("x", mass, mu)
    with pytest.raises(GloveboxError, match="unknown gripper mode"):
        build_world([], mode="fist")
    with pytest.raises(GloveboxError, match="unique"):
        build_world([PlacedObject(catalog_name="small_can", x=0.4, y=0.0)] * 2)


def test_hand_has_three_underactuated_fingers(catalog_world):
    m = catalog_world.model
    for f in FINGERS:
        t = m.tendon(f"finger_{f}_drive")
        assert m.tendon_num[t.id] == 3  # one drive per finger, on its three phalanx joints
        assert m.actuator(f"finger_{f}_drive").trntype == mujoco.mjtTrn.mjTRN_TENDON
    assert active_fingers("scissor") == ("b", "c")


def _close_on(mode, catalog_name=None, centre_beyond_tcp_m=None):
    """The hand welded in a side grasp (TCP 0.09 m above the floor, approach along the base x, closing along the
    base y), closing on a catalog can whose side is 1 cm from the palm (or whose axis is ``centre_beyond_tcp_m``
    beyond the TCP), or on nothing."""
    rot = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # TCP axes x = base x, y = −base z, z = base y
    objects = []
    if catalog_name:
        r = default_catalog().get(catalog_name).radius
        x = 0.5 + (r + 0.01 - 0.035 if centre_beyond_tcp_m is None else centre_beyond_tcp_m)
        objects = [PlacedObject(catalog_name=catalog_name, x=x, y=0.0)]
    w = build_world(objects, mode=mode, hand_at=(np.array([0.5, 0.0, 0.09]), rot))
    hand = HandCloser(w)
    hand.close()
    for _ in range(2000):
        hand.step(w.model.opt.timestep)
        mujoco.mj_step(w.model, w.data)
        if hand.settled():
            break
    q = {f: [float(w.data.qpos[w.model.jnt_qposadr[w.model.joint(f"finger_{f}_{i}").id]]) for i in (1, 2, 3)]
         for f in FINGERS}
    return hand.states(), q


@pytest.mark.parametrize("mode", ["basic", "pinch"])
def test_free_closing_is_rigid_then_full_and_reports_no_object(mode):
    states, q = _close_on(mode)
    for s in states:
        assert s.stalled is False or s.object_detected is False
        assert s.tendon_rad == pytest.approx(tendon_full_rad(mode), abs=0.02)
        assert s.position >= 250 and not s.object_detected


def test_a_fingertip_contact_keeps_a_pinch_finger_straight_and_curls_a_wrap_finger():
    """The small can's axis where a pinch's fingertips meet a 6 cm width: only the tips touch it. In pinch mode the
    tip load presses the medial and distal phalanges against their straight stops (robotiq_hand.PINCH_TENDON_COEF);
    with the wrap transmission of the other modes the same load curls the distal phalanx."""
    from robots.gripper import pinch_contact_beyond_tcp_m

    beyond = pinch_contact_beyond_tcp_m(0.06)
    pinch, q_pinch = _close_on("pinch", "small_can", centre_beyond_tcp_m=beyond)
    assert [s.object_detected for s in pinch] == [True, True, True]
    assert all(q_pinch[f][1] < 0.05 and q_pinch[f][2] < 0.05 for f in FINGERS), q_pinch
    _, q_wrap = _close_on("basic", "small_can", centre_beyond_tcp_m=beyond)
    assert max(q_wrap[f][1] + q_wrap[f][2] for f in FINGERS) > 0.2, q_wrap


def test_distal_phalanges_wrap_when_the_proximal_is_blocked():
    # a large can under the downward hand: the fingers touch it, stall on it, and the distal joints flex
    states, q = _close_on("wide", "large_can")
    detected = [s for s in states if s.object_detected]
    assert len(detected) == 3
    for f in FINGERS:
        assert q[f][0] < 1.2  # the proximal stopped short of its stop ...
        assert q[f][1] + q[f][2] > 0.3  # ... and the medial/distal flexed around the object


def test_scissor_closes_b_and_c_towards_each_other_and_leaves_a_open():
    rot = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    w = build_world([], mode="scissor", hand_at=(np.array([0.5, 0.0, 0.3]), rot))
    m, d = w.model, w.data

    def tip(f):  # fingertip in the TCP frame
        b = m.body(f"finger_{f}_3").id
        p, r = w.tcp_pose()
        return r.T @ (d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.array([0.035, 0, 0]) - p)

    before = {f: tip(f) for f in FINGERS}
    hand = HandCloser(w)
    hand.close()
    for _ in range(300):
        hand.step(m.opt.timestep)
        mujoco.mj_step(m, d)
    after = {f: tip(f) for f in FINGERS}
    np.testing.assert_allclose(after["a"], before["a"], atol=1e-3)  # A stays open
    assert before["b"][1] > 0 and after["b"][1] < before["b"][1] - 0.01  # B moves across y towards C
    assert before["c"][1] < 0 and after["c"][1] > before["c"][1] + 0.01
    assert abs(after["b"][2] - before["b"][2]) < 0.005  # in its scissor plane


def test_object_physics_is_the_catalogs_mass_and_friction(tmp_path):
    from robots.catalog import CATALOG_PATH

    physics = load_object_physics()
    for entry in default_catalog():
        assert (physics[entry.name].mass_kg, physics[entry.name].friction) == (entry.mass_kg, entry.friction)
        assert entry.mass_kg > 0 and 0 <= entry.friction <= 5
    edited = tmp_path / "objects.toml"
    edited.write_text(CATALOG_PATH.read_text().replace("mass_kg = 0.19", "mass_kg = 0.33", 1))
    assert load_object_physics(edited)["small_can"].mass_kg == 0.33
    assert not (CATALOG_PATH.parent / "physics" / "materials.toml").exists()
