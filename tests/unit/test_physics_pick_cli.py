"""`glovebox pick --local --physics`: the same side grasp of the small can holds at the catalog friction and does
not at friction 0.02 (the physics decides, not the kinematic replay); --mass/--friction without --physics refused."""

import json

import mujoco
import pytest

from nodes.cli.main import main as glovebox


def _pick(capsys, *extra):
    code = glovebox(["pick", "--local", "--physics", "--object", "small_can", "--at", "0.45", "0.1", "--json", *extra])
    return code, json.loads(capsys.readouterr().out)


def test_held_at_catalog_friction_and_not_at_0_02(capsys):
    code, held = _pick(capsys)
    assert code == 0 and held["success"] and held["reason"] == "ok"
    o = held["outcome"]
    assert o["held"] and o["lift_height_m"] > 0.09 and o["slip_m"] < 0.005 and o["source"] == "physics"
    assert o["physics_engine"] == f"MuJoCo {mujoco.__version__}"
    assert o["object_detected"] == [True, True, True]  # basic mode: all three fingers stall on the can
    code, slipped = _pick(capsys, "--friction", "0.02")
    # the fingers slide on the can: not lifted, or (their stall pattern not the can's) aborted and backed off
    assert code == 1 and not slipped["success"] and slipped["reason"] in ("not_held", "aborted")
    assert not slipped["outcome"]["held"] and not slipped["outcome"]["lifted"]
    assert slipped["outcome"]["reason"]  # says why
    # same plan and trajectory: only the physics differs
    assert held["plan"]["eef"] == slipped["plan"]["eef"] and held["trajectory"] == slipped["trajectory"]


@pytest.mark.parametrize("flags", [["--mass", "2"], ["--friction", "0.3"]])
def test_physics_overrides_need_physics(capsys, flags):
    code = glovebox(["pick", "--local", "--object", "small_can", "--at", "0.45", "0.1", *flags])
    assert code == 2 and "--physics" in capsys.readouterr().err
