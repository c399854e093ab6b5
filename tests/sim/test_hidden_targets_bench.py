"""benchmarks/hidden_targets.py: its generated scenes are valid and laid out as it says, and its episodes end as
the episode checks say (a target out of view: no-target; one beside the occluder: learned)."""

from __future__ import annotations

import json
import math

import pytest

from sim.scene.spec import parse_scene
from sim.world.objects import max_footprint_radius
from tests.conftest import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("hidden_targets")


def _where(raw, object_id):
    o = next(o for o in raw["objects"] if o["id"] == object_id)
    return o["x"], o["y"], max_footprint_radius(o["class"])


@pytest.mark.parametrize("seed", [5, 6])
def test_scenes_are_valid_and_hidden_targets_stand_behind_the_occluder(bench, seed):
    hidden = 0
    for i in range(40):
        raw = bench.scene_dict(seed, i)
        assert raw == bench.scene_dict(seed, i)  # the seed and index alone decide the scene
        scene = parse_scene(bench.scene_file(raw), source=raw["name"])
        assert scene.human.target == "target"
        tx, ty, rt = _where(raw, "target")
        ox, oy, ro = _where(raw, "occluder")
        d_o = math.hypot(ox, oy)
        # distance of the target's centre from the robot's line of sight through the occluder (robot at the origin)
        off_line = abs(tx * oy - ty * ox) / d_o
        if raw["_hidden"]:
            hidden += 1
            assert off_line < 2e-3 and math.hypot(tx, ty) >= d_o + ro + rt + 0.1 - 2e-3
        else:
            assert off_line >= ro + rt + 0.35 - 2e-3
    assert 15 <= hidden <= 30  # about HIDDEN_SHARE of 40


def test_episodes_end_as_the_checks_say(bench, capsys):
    """Seed 6 scene 0: the target wholly hidden (no visible pixel), the robot answers no-target; scene 1: the
    target beside the occluder, learned by orbit."""
    assert bench.main(["--scenes", "2", "--seed", "6", "--boxes", "truth", "--views", "6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["results"]["truth"]["episodes"]
    assert [r["hidden"] for r in rows] == [True, False]
    assert rows[0]["target_visible_pixels"] == 0 and rows[0]["outcome"] == "no-target" and rows[0]["correct"]
    assert rows[1]["target_visible_pixels"] > 500 and rows[1]["outcome"] == "learned-right" and rows[1]["correct"]
    assert out["results"]["truth"]["hidden"]["n"] == 1 and out["results"]["truth"]["visible"]["right"] == 1


@pytest.mark.parametrize(
    ("argv", "named"), [(["--scenes", "0"], "--scenes"), (["--boxes", "gt"], "--boxes"), (["--views", "1"], "--views")]
)
def test_bad_options_are_named(bench, capsys, argv, named):
    with pytest.raises(SystemExit) as exc:
        bench.main(argv)
    assert exc.value.code == 2 and named in capsys.readouterr().err
