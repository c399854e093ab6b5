"""Distractor clutter: meshes within their bounds and reproducible, placed in view, kept out of the floor classes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.scene.sampler import SAMPLER_PRESETS, SamplerConfig, _sight_distance, camera_pose, sample_scene
from sim.scene.spec import parse_scene
from sim.world.distractors import CLUTTER_KINDS
from sim.world.objects import CLASSES, DISTRACTORS, build_object, max_footprint_radius

SEEDS = range(40)


@pytest.fixture(scope="module")
def built():
    return {c: [build_object(c, np.random.default_rng(s), instance=f"d{s}") for s in SEEDS] for c in DISTRACTORS}


def test_distractors_are_not_floor_classes_nor_held_out_shapes():
    from sim.scene.sampler import HELD_OUT_CLASSES

    assert len(DISTRACTORS) == 6 and not set(DISTRACTORS) & set(CLASSES)
    assert not set(DISTRACTORS) & set(HELD_OUT_CLASSES)
    assert "distractor_shade" in DISTRACTORS and "distractor_shade" not in CLUTTER_KINDS


@pytest.mark.parametrize("cls", DISTRACTORS)
def test_bounds_footprint_and_size(built, cls):
    bound = max_footprint_radius(cls)
    radii, heights = [], []
    for o in built[cls]:
        v = np.vstack([pt.mesh.vertices for pt in o.parts])
        assert abs(v[:, 2].min()) < 1e-9
        np.testing.assert_allclose(o.bounds[0, :2] + o.bounds[1, :2], 0.0, atol=1e-9)  # centred
        r = np.hypot(v[:, 0], v[:, 1]).max()
        assert r <= o.footprint_radius + 1e-12 <= bound + 1e-12
        assert 0 < o.triangles <= 2500
        for pt in o.parts:
            assert pt.mesh.volume > 0 and all(0.0 <= c <= 1.0 for c in pt.color)
        radii.append(o.footprint_radius)
        heights.append(o.height)
    assert max(radii) > 0.3 * bound  # the bound is not wildly loose
    assert 0.3 < min(heights) and max(heights) < 2.5
    assert np.median(heights) > 0.8  # clutter is tall: that is what it is for


@pytest.mark.parametrize("cls", DISTRACTORS)
def test_deterministic_and_varied(cls):
    a = build_object(cls, np.random.default_rng(5))
    b = build_object(cls, np.random.default_rng(5))
    c = build_object(cls, np.random.default_rng(6))
    assert [pt.mesh.vertices.tobytes() for pt in a.parts] == [pt.mesh.vertices.tobytes() for pt in b.parts]
    assert [pt.color for pt in a.parts] == [pt.color for pt in b.parts]
    assert a.bounds.tobytes() != c.bounds.tobytes()


def test_unknown_distractor_error_names_the_known_ones():
    with pytest.raises(ValueError, match="distractor_post"):
        build_object("distractor_lamp", np.random.default_rng(0))
    with pytest.raises(ValueError, match="SamplerConfig.distractors: unknown distractor 'lamp'"):
        SamplerConfig(distractors=("lamp",), distractor_range=(1, 2))
    with pytest.raises(ValueError, match="distractors is empty"):
        SamplerConfig(distractor_range=(1, 2))
    with pytest.raises(ValueError, match="distractor_range"):
        SamplerConfig(distractors=DISTRACTORS, distractor_range=(3, 1))


def test_clutter_preset_is_train_plus_distractors_and_keeps_the_layout():
    train, clutter = SAMPLER_PRESETS["train"], SAMPLER_PRESETS["train-clutter"]
    assert replace(clutter, distractors=(), distractor_range=(0, 0)) == train
    n_placed = 0
    for i in range(12):
        a, b = sample_scene(17, i, train), sample_scene(17, i, clutter)
        # the person, room, light, robot and floor objects are those of the plain train scene
        assert (a.human, a.room, a.lighting, a.robot, a.seed) == (b.human, b.room, b.lighting, b.robot, b.seed)
        k = len(a.objects)
        assert b.objects[:k] == a.objects
        extra = b.objects[k:]
        assert len(extra) <= 4 and all(o.class_name in CLUTTER_KINDS and o.id.startswith("clutter") for o in extra)
        assert b.human.target is None or not b.human.target.startswith("clutter")
        T = camera_pose(b.robot)
        C = T[:3, 3]
        heading = math.atan2(T[1, 2], T[0, 2])
        from sim.scene.sampler import _person_of

        palm = _person_of(b).palm
        for o in extra:
            d = math.hypot(o.x - C[0], o.y - C[1])
            off = math.degrees(math.atan2(o.y - C[1], o.x - C[0]) - heading)
            off = (off + 180.0) % 360.0 - 180.0
            assert 0.7 - 1e-3 <= d <= 4.5 + 1e-3 and abs(off) <= 28.0 + 0.1
            assert _sight_distance(C, palm, o.x, o.y) > max_footprint_radius(o.class_name, o.scale) + 0.05 - 1e-3
        n_placed += len(extra)
        # the scene file reproduces the distractors
        assert parse_scene(b.to_dict()).objects == b.objects
    assert n_placed >= 12  # 1-4 drawn per scene, the room rarely leaves no spot


def test_shades_preset_is_train_plus_floor_lights():
    train, shades = SAMPLER_PRESETS["train"], SAMPLER_PRESETS["train-shades"]
    assert replace(shades, distractors=(), distractor_range=(0, 0)) == train
    assert shades.distractors == ("distractor_shade",) and shades.distractor_range == (1, 3)
    drawn = [o for i in range(12) for o in sample_scene(18, i, shades).objects if o.id.startswith("clutter")]
    assert len(drawn) >= 12 and {o.class_name for o in drawn} == {"distractor_shade"}
    assert SAMPLER_PRESETS["train-clutter"].distractors == CLUTTER_KINDS  # its data sets keep their bytes


def test_shade_is_a_pole_carrying_a_shade_above_head_height_often():
    tops = []
    for s in SEEDS:
        o = build_object("distractor_shade", np.random.default_rng(s))
        names = [pt.name.split("/")[-1] for pt in o.parts]
        assert names == ["pole", "shade"]
        shade = o.parts[1].mesh
        pole_top = o.parts[0].mesh.vertices[:, 2].max()
        assert shade.vertices[:, 2].max() >= pole_top - 1e-9  # the shade sits on the pole's end
        tops.append(o.height)
    assert len(tops) == len(SEEDS) and min(tops) >= 0.9 and sum(t > 1.5 for t in tops) >= len(SEEDS) // 3


def test_rendered_clutter_is_seen(make_sim):
    seen = 0
    for i in range(3):
        sc = sample_scene(29, i, SAMPLER_PRESETS["train-clutter"], band="mid")
        truth = make_sim(sc).render().truth
        seen += sum(o.visible_pixels > 100 for o in truth.objects if o.class_name in DISTRACTORS)
    assert seen >= 2


def test_dataset_records_distractors_only_where_drawn():
    from sim.data.dataset import DatasetSpec, _sampler_record, sampler_config

    plain = _sampler_record(sampler_config(DatasetSpec(scenes=1, seed=1, sampler="train")))
    clutter = _sampler_record(sampler_config(DatasetSpec(scenes=1, seed=1, sampler="train-clutter")))
    assert "distractors" not in plain and "distractor_range" not in plain  # older data sets keep their bytes
    assert clutter["distractors"] == list(CLUTTER_KINDS) and clutter["distractor_range"] == [1, 4]
    assert {k: v for k, v in clutter.items() if not k.startswith("distractor")} == plain
