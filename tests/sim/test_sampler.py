"""The seeded scene sampler: determinism, validity, band and visibility of the hand (predicted and rendered), mixes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pointcog.types import INSTANCE_IDS, band_of
from sim.body.mannequin import POINTING_GESTURES
from sim.scene.sampler import SamplerConfig, hand_in_view, predicted_hand_distance, sample_scene, sample_views, scene_seed
from sim.scene.spec import load_scene, parse_scene, save_scene

N_MIX = 300


@pytest.fixture(scope="module")
def many():
    """300 scenes of one data set with the default config (about 10 s)."""
    return [sample_scene(42, i) for i in range(N_MIX)]


def _facing(scene) -> bool:
    """The person faces the robot: the robot within 30 deg of their heading."""
    h, r = scene.human, scene.robot
    a = math.atan2(r.y - h.y, r.x - h.x) - math.radians(h.yaw_deg)
    return abs(math.atan2(math.sin(a), math.cos(a))) < math.radians(30.0)


def test_deterministic_in_seed_and_index():
    a, b = sample_scene(3, 17), sample_scene(3, 17)
    assert a.to_dict() == b.to_dict()
    assert sample_scene(3, 18).to_dict() != a.to_dict()
    assert sample_scene(4, 17).to_dict() != a.to_dict()
    assert a.name == "scene-000017"
    assert a.seed == scene_seed(3, 17) != sample_scene(3, 18).seed
    assert sample_scene(3, 17, band="far").to_dict() == sample_scene(3, 17, band="far").to_dict()


def test_retry_zero_is_the_plain_scene_and_retries_redraw():
    plain = sample_scene(3, 17, band="close")
    assert sample_scene(3, 17, band="close", retry=0).to_dict() == plain.to_dict()
    assert scene_seed(3, 17, retry=0) == scene_seed(3, 17) == plain.seed
    again = sample_scene(3, 17, band="close", retry=1)
    assert again.to_dict() == sample_scene(3, 17, band="close", retry=1).to_dict()
    assert again.seed == scene_seed(3, 17, 1) != plain.seed and again.name == plain.name
    assert again.seed != sample_scene(3, 17, band="close", retry=2).seed
    with pytest.raises(ValueError):
        sample_scene(3, 17, retry=-1)


def test_every_scene_valid_and_round_trips_yaml(many, tmp_path):
    for i, sc in enumerate(many):
        parse_scene(sc.to_dict())  # raises SceneError on any overlap / out-of-room / bad field
        if i < 60:
            path = tmp_path / f"{sc.name}.yaml"
            save_scene(sc, path)
            back = load_scene(path)
            assert replace(back, source=sc.source) == sc
        assert 1 <= len(sc.objects) <= 8
        if sc.human.gesture in POINTING_GESTURES:
            assert sc.human.target is not None
        else:
            assert sc.human.target is None
        assert -25.0 <= sc.robot.camera_pitch_deg <= 5.0


def test_predicted_band_matches_drawn_band_and_hand_visible(many):
    for band in ("close", "mid", "far"):
        for i in range(8):
            sc = sample_scene(9, i, band=band)
            assert band_of(predicted_hand_distance(sc)) == band
            assert hand_in_view(sc)
    for sc in many[:50]:
        assert band_of(predicted_hand_distance(sc)) in ("close", "mid", "far")
        assert hand_in_view(sc)


def test_mix_pointing_facing_bands_hands(many):
    pointing = np.mean([sc.human.gesture in POINTING_GESTURES for sc in many])
    assert abs(pointing - 0.7) <= 0.06, pointing
    facing = np.mean([_facing(sc) for sc in many])
    assert facing > 0.05, facing
    bands = [band_of(predicted_hand_distance(sc)) for sc in many]
    for b in ("close", "mid", "far"):
        assert 0.25 < bands.count(b) / N_MIX < 0.42, (b, bands.count(b))
    left = np.mean([sc.human.hand == "left" for sc in many])
    assert 0.12 < left < 0.28
    gestures = {sc.human.gesture for sc in many}
    assert {"point", "point-thumb-out", "relaxed", "fist"} <= gestures


def test_thesis_mix_and_config_ranges():
    # the Anny body with the config's ranges; no look (the look's floor takes its colour from its texture)
    cfg = SamplerConfig.thesis_mix(
        pointing_ratio=1.0,
        height_range=(1.6, 1.7),
        room_size_range=(9.0, 9.5),
        skin_tones=((0.3, 0.2, 0.1),),
        floor_colors=((0.1, 0.2, 0.3),),
        body_ranges="config",
        look=False,
    )
    assert cfg.band_weights == (41.0, 169.0, 77.0)
    scenes = [sample_scene(5, i, cfg) for i in range(40)]
    assert all(sc.human.gesture in POINTING_GESTURES for sc in scenes)
    assert all(1.6 <= sc.human.height <= 1.7 for sc in scenes)
    assert all(9.0 <= s <= 9.5 for sc in scenes for s in sc.room.size)
    assert all(sc.human.skin_color == (0.3, 0.2, 0.1) and sc.room.floor_color == (0.1, 0.2, 0.3) for sc in scenes)
    bands = [band_of(predicted_hand_distance(sc)) for sc in scenes]
    assert bands.count("mid") > bands.count("close")
    only_far = SamplerConfig(bands=("far",), pointing_ratio=0.0, other_gestures=("wave",))
    for i in range(5):
        sc = sample_scene(1, i, only_far)
        assert sc.human.gesture == "wave" and sc.human.target is None
        assert band_of(predicted_hand_distance(sc)) == "far"


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"bands": ("close", "near")}, "near"),
        ({"pointing_gestures": ("point", "fist")}, "fist"),
        ({"other_gestures": ("salute",)}, "salute"),
        ({"classes": ("chair", "sofa")}, "sofa"),
        ({"profile": "kinect2"}, "kinect2"),
        ({"pointing_ratio": 1.5}, "pointing_ratio"),
        ({"min_objects": 5, "max_objects": 2}, "min_objects"),
        ({"height_range": (1.9, 1.6)}, "height_range"),
        ({"ambient_range": (0.6, 0.2)}, "ambient_range"),
        ({"band_weights": (1.0, 2.0)}, "band_weights"),
        ({"wrist_deviation_max_deg": 90.0}, "wrist_deviation_max_deg"),
    ],
)
def test_config_validation_names_the_bad_value(kw, name):
    with pytest.raises(ValueError, match=name):
        SamplerConfig(**kw)


def test_sample_views_all_in_band_and_visible():
    sc = sample_scene(11, 2, band="mid")
    views = sample_views(sc, 5, seed=1)
    assert len(views) == 5 and views[0] == sc.robot
    assert len(set(views)) == 5
    assert sample_views(sc, 5, seed=1) == views
    for v in views:
        moved = replace(sc, robot=v)
        parse_scene(moved.to_dict())
        assert band_of(predicted_hand_distance(moved)) == "mid"
        assert hand_in_view(moved)
    far = sample_views(sc, 3, seed=1, band="far")
    assert all(band_of(predicted_hand_distance(replace(sc, robot=v))) == "far" for v in far)


def test_rendered_truth_matches_prediction(make_sim):
    """About 10 renders: the simulator's recorded hand distance is the predicted one, in band, hand in the image."""
    scenes = [sample_scene(21, i, band=b) for b in ("close", "mid", "far") for i in range(3)]
    for sc in scenes:
        f = make_sim(sc).render()
        want = predicted_hand_distance(sc)
        assert f.truth.hand_distance == pytest.approx(want, abs=1e-9)
        assert f.truth.band == band_of(want)
        assert f.truth.hand_box is not None
        assert (f.mask == INSTANCE_IDS["hand"]).sum() > 20


def test_rendered_view_from_sample_views(make_sim):
    sc = sample_scene(11, 2, band="close")
    v = sample_views(sc, 3, seed=2)[2]
    f = make_sim(replace(sc, robot=v)).render()
    assert f.truth.band == "close"
    assert (f.mask == INSTANCE_IDS["hand"]).sum() > 20


def test_failure_names_seed_index_band():
    cfg = SamplerConfig(room_size_range=(4.0, 4.0), pointing_ratio=1.0, target_distance_range=(6.0, 7.0))
    with pytest.raises(RuntimeError, match=r"seed=3 index=4 band='far'"):
        sample_scene(3, 4, cfg, band="far")


def test_pointing_scenes_show_their_target_where_the_geometry_allows():
    from sim.scene.sampler import predicted_hand_distance, target_in_view

    seen = {"close": [], "mid": [], "far": []}
    for i in range(45):
        sc = sample_scene(17, i, SamplerConfig(pointing_ratio=1.0))
        seen[band_of(predicted_hand_distance(sc))].append(target_in_view(sc))
    assert all(seen["mid"]) and all(seen["far"]) and len(seen["mid"]) > 5 and len(seen["far"]) > 5
    assert np.mean(seen["close"]) > 0.5  # a close hand is high in an upward view: best effort


def test_rendered_targets_are_visible(make_sim):
    for i in range(3):
        sc = sample_scene(23, i, SamplerConfig(pointing_ratio=1.0), band="mid")
        truth = make_sim(sc).render().truth
        assert truth.object(truth.target_id).visible_pixels > 200


def test_presets_keep_out_classes_gestures_and_ranges():
    from sim.scene.sampler import HELD_OUT_CLASSES, HELD_OUT_GESTURES, HELD_OUT_SKIN, SAMPLER_PRESETS

    train, held = SAMPLER_PRESETS["train"], SAMPLER_PRESETS["held-out"]
    assert not set(train.classes) & set(HELD_OUT_CLASSES) and set(HELD_OUT_CLASSES) <= set(held.classes)
    assert not set(train.pointing_gestures + train.other_gestures) & set(HELD_OUT_GESTURES)
    assert set(HELD_OUT_GESTURES) <= set(held.pointing_gestures + held.other_gestures)
    # held-out ranges lie outside the train ranges
    assert held.height_range[1] <= train.height_range[0] and held.build_range[0] >= train.build_range[1]
    assert held.ambient_range[1] <= train.ambient_range[0] and held.sun_intensity_range[0] >= train.sun_intensity_range[1]
    assert held.clothes_value_range[0] >= train.clothes_value_range[1]
    assert not set(HELD_OUT_SKIN) & set(train.skin_tones)
    scenes = [sample_scene(5, i, held) for i in range(12)]
    assert all(held.height_range[0] <= s.human.height <= held.height_range[1] for s in scenes)
    assert all(o.class_name in held.classes for s in scenes for o in s.objects)


def _angles_from(C: np.ndarray, cam_z: float, point: np.ndarray) -> tuple[float, float]:
    """(bearing, elevation) in degrees of ``point`` seen from floor position ``C`` at height ``cam_z``."""
    d = point[:2] - C
    return math.degrees(math.atan2(d[1], d[0])), math.degrees(math.atan2(point[2] - cam_z, float(np.hypot(*d))))


@pytest.mark.parametrize("jitter", [(-1.0, -1.0), (0.0, 0.0), (1.0, 1.0), (0.3, -0.7)])
def test_the_aim_frames_palm_and_target_together(jitter):
    from sim.scene.sampler import PITCH_RANGE, _aim

    half = (25.0, 19.0)
    C, cam_z = np.array([0.0, 0.0]), 0.5
    palm = np.array([2.0, 0.0, 1.2])  # 19.3 deg up, straight ahead
    target = np.array([2.2, 1.2, 0.1])  # 28.6 deg to the left, 9.0 deg down: not in a palm-centred view
    yaw, pitch = _aim(C, palm, palm[2] - cam_z, cam_z, *jitter, target, half)
    for point in (palm, target):
        bearing, elev = _angles_from(C, cam_z, point)
        assert abs(bearing - math.degrees(yaw)) <= half[0] + 1e-9
        assert abs(elev + pitch) <= half[1] + 1e-9  # pitch is positive looking down
    assert PITCH_RANGE[0] <= pitch <= PITCH_RANGE[1]


def test_the_aim_gives_up_where_palm_and_target_cannot_share_the_view():
    from sim.scene.sampler import _aim

    C, cam_z = np.array([0.0, 0.0]), 0.5
    palm = np.array([2.0, 0.0, 1.2])
    beside = np.array([0.0, 2.0, 0.1])  # 90 deg to the left
    assert _aim(C, palm, palm[2] - cam_z, cam_z, 0.0, 0.0, beside, (25.0, 19.0)) is None
    below = np.array([0.6, 0.0, 0.0])  # 39.8 deg down: 59 deg from the palm, more than the 38 deg of view
    assert _aim(C, palm, palm[2] - cam_z, cam_z, 0.0, 0.0, below, (25.0, 19.0)) is None


def test_the_aim_keeps_the_palm_jitter_where_the_target_is_in_view_anyway():
    from sim.scene.sampler import _aim

    C, cam_z = np.array([0.0, 0.0]), 0.5
    palm = np.array([3.0, 0.0, 1.0])
    target = np.array([3.0, 0.1, 1.0])  # beside the palm: any palm jitter frames it
    alone = _aim(C, palm, palm[2] - cam_z, cam_z, 0.5, -0.5, None, (25.0, 19.0))
    both = _aim(C, palm, palm[2] - cam_z, cam_z, 0.5, -0.5, target, (25.0, 19.0))
    assert alone is not None and both is not None
    assert math.degrees(both[0]) == pytest.approx(14.0 * 0.5)  # the palm's own +-14 deg yaw jitter
    assert both[1] == pytest.approx(alone[1], abs=1e-9)
