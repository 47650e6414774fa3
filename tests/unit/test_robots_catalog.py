"""The object catalog and the glovebox geometry that planner and perception share."""

import math

import numpy as np
import pytest

from msgs.errors import GloveboxError
from robots.catalog import CATALOG_PATH, Catalog, UnknownObjectError, default_catalog
from robots.glovebox import GLOVEBOX_PATH, GloveboxConfig

LANL = {"small_can", "medium_can", "large_can", "small_bowl", "large_bowl", "sealing_tape", "scale",
        "t_fitting", "lathe_tool", "broom"}


def test_the_ten_lanl_objects_with_the_thesis_sizes():
    cat = default_catalog()
    assert set(cat.names) == LANL
    # thesis §5.4/5.5: cylinders of radius 3 and 6 cm, bowls of radius 6 and 10 cm
    assert cat.get("small_can").radius == pytest.approx(0.03)
    assert cat.get("large_can").radius == pytest.approx(0.06)
    assert cat.get("small_bowl").radius == pytest.approx(0.06)
    assert cat.get("large_bowl").radius == pytest.approx(0.10)
    for obj in cat:
        assert obj.height > 0 and obj.primitive in ("cylinder", "bowl", "box")
        assert 0 <= obj.grasp_offset[2] <= obj.height + 1e-9, obj.name


def test_footprint_radius_holds_every_part():
    for obj in default_catalog():
        for part in obj.parts:
            if part.shape == "box":
                corner = math.hypot(abs(part.center[0]) + part.size[0] / 2, abs(part.center[1]) + part.size[1] / 2)
            elif part.shape == "hcylinder":
                corner = math.hypot(abs(part.center[0]) + part.length / 2, abs(part.center[1]) + part.radius)
            else:
                corner = part.radius
            assert corner <= obj.footprint_radius + 1e-12, (obj.name, part.shape)


def test_unknown_name_and_bad_entries_are_refused_with_a_reason(tmp_path):
    with pytest.raises(UnknownObjectError, match="unknown object 'teapot'"):
        default_catalog().get("teapot")
    bad = tmp_path / "bad.toml"
    bad.write_text('[[objects]]\nname = "x"\ncategory = "cylinder"\nprimitive = "cylinder"\nradius = -0.1\n'
                   'height = 0.1\ngrasp_offset = [0, 0, 0.05]\nsymmetric = true\nmass_kg = 0.2\nfriction = 0.5\n'
                   'parts = [{ shape = "cylinder", radius = 0.1, height = 0.1 }]\n')
    with pytest.raises(GloveboxError, match="sizes must be positive"):
        Catalog.load(bad)
    bad.write_text(bad.read_text().replace("radius = -0.1", "radius = 0.1\ncolour = 3"))
    with pytest.raises(GloveboxError, match="colour"):
        Catalog.load(bad)


def test_glovebox_walls_leave_the_gloveport_and_window_open():
    box = GloveboxConfig.load()
    front = [b for b in box.boxes() if b.name.startswith("front_wall")]
    assert front

    def covered(y, z):
        return any(abs(y - b.center[1]) <= b.size[1] / 2 and abs(z - b.center[2]) <= b.size[2] / 2 for b in front)

    assert not covered(*box.gloveport.center_yz)
    assert not covered(*box.window.center_yz)
    assert covered(-0.45, 0.9)  # a corner of the wall is wall
    assert box.contains(np.array([0.45, 0.0, 0.05]))
    assert not box.contains(np.array([0.45, 0.0, -0.01]))
    assert {"floor", "ceiling", "back_wall", "left_wall", "right_wall"} <= {b.name for b in box.boxes()}


@pytest.mark.parametrize(("old", "new", "needle"), [
    ("height = 0.10\n", "height = nan\n", "finite"),
    ("grasp_offset = [0.0, 0.0, 0.06]", "grasp_offset = [0.0, 0.0, inf]", "finite"),
    ('{ shape = "cylinder", radius = 0.03, height = 0.10 }', '{ shape = "cylinder", radius = 0.03 }', "height > 0"),
    ("inner_radius = 0.036", "inner_radius = 0.05", "inner_radius < radius"),
    ("thickness = 0.003", "thickness = 0.0", "thickness > 0"),
    ("[[objects]]\nname = \"small_can\"", "[[objects]\nname = \"small_can\"", "catalog"),  # bad TOML
    ("mass_kg = 0.19", "mass_kg = 0.0", "mass_kg must be > 0"),
    ("mass_kg = 0.19", "mass_kg = nan", "finite"),
    ("friction = 0.6", "friction = 7.0", "friction must be in"),
    ("friction = 0.6", "friction = -0.1", "friction must be in"),
    ("mass_kg = 0.19", "mass = 0.19", "mass"),  # missing (and unknown field)
])
def test_catalog_entries_that_would_render_or_plan_wrongly_are_refused(tmp_path, old, new, needle):
    text = CATALOG_PATH.read_text()
    assert old in text
    bad = tmp_path / "objects.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(GloveboxError, match=needle):
        Catalog.load(bad)


def test_glovebox_config_with_nan_bad_toml_or_no_file_is_refused(tmp_path):
    text = GLOVEBOX_PATH.read_text()
    bad = tmp_path / "glovebox.toml"
    nan_floor = text.replace("floor_z = 0.0", "floor_z = nan")
    inf_port = text.replace("half_width = 0.13", "half_width = inf")
    for broken in (nan_floor, inf_port, text + "\n[oops\n"):
        bad.write_text(broken)
        with pytest.raises(GloveboxError, match="glovebox config"):
            GloveboxConfig.load(bad)
    with pytest.raises(GloveboxError, match="glovebox config"):
        GloveboxConfig.load(tmp_path / "missing.toml")


@pytest.mark.parametrize(("old", "new", "message"), [
    ("mass_kg = 0.19", "mas_kg = 0.19",
     "[[objects]] #1 (name = \"small_can\") has no key 'mas_kg' (known: name, category, primitive, height, "
     "grasp_offset, symmetric, parts, mass_kg, friction, radius, size); did you mean 'mass_kg'?"),
    ('{ shape = "cylinder", radius = 0.03, height = 0.10 }', '{ shape = "cylinder", radius = 0.03, hieght = 0.10 }',
     "[[objects.parts]] #1 of [[objects]] #1 (name = \"small_can\") has no key 'hieght' (known: shape, radius, "
     "inner_radius, base_radius, height, thickness, length, z0, size, center); did you mean 'height'?"),
    ("symmetric = true", 'symmetric = "true"',
     '[[objects]] #1 (name = "small_can") symmetric: expected a bool, got str "true"'),
    ("mass_kg = 0.19", 'mass_kg = "0.19"',
     '[[objects]] #1 (name = "small_can") mass_kg: expected a number, got str "0.19"'),
])
def test_a_catalog_typo_is_refused_naming_the_entry_and_the_key(tmp_path, old, new, message):
    text = CATALOG_PATH.read_text()
    assert text.index(old) < text.index('name = "medium_can"')  # the change lands in the first entry
    bad = tmp_path / "objects.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(GloveboxError) as refused:
        Catalog.load(bad)
    assert str(refused.value) == f"catalog {bad}: {message}"


def test_a_glovebox_file_typo_is_refused_naming_the_table_and_the_key(tmp_path):
    bad = tmp_path / "glovebox.toml"
    bad.write_text(GLOVEBOX_PATH.read_text().replace("clearance_m =", "clearence_m =", 1))
    with pytest.raises(GloveboxError, match=r"the top level has no key 'clearence_m' .*did you mean 'clearance_m'\?"):
        GloveboxConfig.load(bad)
