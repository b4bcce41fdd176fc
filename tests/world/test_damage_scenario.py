"""[net.damage] in a scenario: explicit and random items reach the world, reproducibly."""

import pytest

import netpen
from netpen.scenario import ScenarioError, compiled_engine_unsupported, scenario_from_dict
from netpen.sim.build import build_world, camera_images, image_height_px


def _scenario(damage: dict, **extra):
    return scenario_from_dict(
        {"task": "inspection", "net": {"kind": "cage", "damage": damage}, **extra}, source="test"
    )


def test_explicit_and_random_items_add_up_and_follow_the_seed():
    damage = {
        "random_holes": 4,
        "hole_size_m": [0.1, 0.3],
        "distractors": ["ropes", "fouling"],
        "fouling_patches": 2,
        "fish_density_per_m3": 0.7,
        "depth_range_m": [4.0, 9.0],
        "holes": [{"arc_m": 10.0, "depth_m": 5.0, "width_m": 0.4, "height_m": 0.2, "shape": "ellipse"}],
        "ropes": [{"position_m": 3.0}],
    }
    w1 = build_world(_scenario({**damage, "seed": 7}))
    w2 = build_world(_scenario({**damage, "seed": 7}))
    w3 = build_world(_scenario({**damage, "seed": 8}))
    d = w1.damage
    assert len(d.holes) == 5 and d.holes[0].arc_m == 10.0 and d.holes[0].shape == "ellipse"
    assert all(0.1 <= h.width_m <= 0.3 and 4.0 <= h.depth_m <= 9.0 for h in d.holes[1:])
    assert len(d.ropes) == 1 + 8  # the explicit seam and one rope per mooring point
    assert len(d.fouling) == 2 and d.fish.density_per_m3 == 0.7 and not d.broken
    assert d == w2.damage and d.holes[1:] != w3.damage.holes[1:]
    assert w1.camera is not None and w1.camera.params.height_px == image_height_px(_scenario(damage))


def test_images_default_to_on_with_damage_and_need_the_python_engine():
    s = _scenario({"random_holes": 1})
    assert camera_images(s) and not camera_images(netpen.default_scenario())
    assert "net.damage" in compiled_engine_unsupported(s)
    with pytest.raises(ScenarioError, match="compiled"):
        s.with_changes(**{"sim.engine": "compiled"})
    off = s.with_changes(**{"camera.images": False})
    assert not camera_images(off) and build_world(off).camera is None


@pytest.mark.parametrize(
    "damage, message",
    [
        ({"hole_size_m": [0.5, 0.1]}, "hole_size_m"),
        ({"depth_range_m": [5.0, 2.0]}, "depth_range_m"),
        ({"distractors": ["whales"]}, "distractors"),
        ({"holes": [{"depth_m": 3.0}]}, "arc_m"),
    ],
)
def test_bad_damage_tables_name_the_field(damage, message):
    with pytest.raises(ScenarioError, match=message):
        _scenario(damage)


def test_a_deformed_cage_cannot_carry_rendered_damage():
    with pytest.raises(ScenarioError, match="damage"):
        scenario_from_dict(
            {"net": {"kind": "cage", "current_deformation": True, "damage": {"random_holes": 1}}}, source="t"
        )
