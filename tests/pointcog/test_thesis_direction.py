"""The thesis method's documented choices (pointcog.direction._thesis, ThesisReading), each on a synthetic point
cloud with a known answer, and the ``thesis`` sampler preset (sim.scene.sampler)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pointcog import direction
from pointcog.direction import DirectionConfig, ThesisConfig, ThesisReading
from pointcog.segment import HandSegment

# Local frame of the synthetic hand: x = the finger (pointing), y = across the knuckles, z = the fist's thickness.
PALM_LO, PALM_HI = np.array([-0.10, -0.04, -0.02]), np.array([0.0, 0.04, 0.02])
FINGER_Y, FINGER_Z, FINGER_R, FINGER_LEN = 0.0, 0.005, 0.009, 0.08


def _rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _grid(lo: np.ndarray, hi: np.ndarray, step: float) -> np.ndarray:
    axes = [np.arange(a + step / 2, b, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _local_hand(step: float = 0.004) -> tuple[np.ndarray, np.ndarray]:
    """(palm, finger) points on one regular grid (the same density): a fist box and a finger (cylinder) leaving it
    along +x from the middle of its width, a little above the middle of its thickness. (An index finger at the fist's
    edge tilts v0, and H2 with it, by ~10 deg: not a known answer, the ablation's matter.)"""
    palm = _grid(PALM_LO, PALM_HI, step)
    box = _grid(
        np.array([0.0, FINGER_Y - FINGER_R, FINGER_Z - FINGER_R]), np.array([FINGER_LEN, FINGER_Y + FINGER_R, FINGER_Z + FINGER_R]), step
    )
    finger = box[np.hypot(box[:, 1] - FINGER_Y, box[:, 2] - FINGER_Z) <= FINGER_R]
    return palm, finger


class Hand:
    """The synthetic hand in the camera frame: rotation R (local -> camera), centre 1.3 m in front of the camera."""

    def __init__(self, seed: int = 3) -> None:
        self.R = _rotation(seed)
        self.at = np.array([0.1, -0.05, 1.3])
        palm, finger = _local_hand()
        self.n_palm = len(palm)
        self.points = self.cam(np.vstack([palm, finger]))
        self.finger = self.cam(finger)
        self.axis = self.R[:, 0]  # the finger's direction, the known answer
        t = np.linspace(-0.35, -0.12, 60)
        self.arm = self.cam(np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=1))  # the forearm, behind the fist
        self.behind = self.cam(np.array([-0.45, -0.1, 0.0]))  # a human centre behind the hand

    def cam(self, local: np.ndarray) -> np.ndarray:
        return local @ self.R.T + self.at

    def local(self, cam: np.ndarray) -> np.ndarray:
        return (cam - self.at) @ self.R

    def segment(self) -> HandSegment:
        return HandSegment(found=True, points=self.points, pixels=np.zeros((len(self.points), 2), np.int32), arm_points=self.arm)


def _deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1))))


def _cfg(**reading: str) -> DirectionConfig:
    return DirectionConfig(method="thesis", thesis=ThesisConfig(reading=ThesisReading(**reading)))


@pytest.fixture(scope="module")
def hand() -> Hand:
    return Hand()


# --------------------------------------------------------------------------- defaults: the text's readings


def test_defaults_are_the_texts_readings_and_table_2_2() -> None:
    cfg = DirectionConfig()
    t = cfg.thesis
    assert (cfg.method, t.n1, t.sigma1, t.n2, t.sigma2) == ("thesis", 3, 2.0, 2, 2.0)
    assert t.reading == ThesisReading("interior", "distance", "sequential", "principal", "human")


def test_a_reading_outside_its_choices_is_named() -> None:
    with pytest.raises(ValueError, match=r"ThesisReading\.sign must be one of .*'human'.*got 'wrist'"):
        ThesisReading(sign="wrist")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- 2. covariance


def test_covariance_axes_are_finger_knuckles_thickness(hand: Hand) -> None:
    _, vals, vecs = direction._axes(hand.points)
    assert vals[0] > vals[1] > vals[2]
    for i in range(3):  # v0 along the finger, v1 across the knuckles, v2 through the fist; the finger at the
        assert abs(vecs[:, i] @ hand.R[:, i]) > 0.95  # fist's edge tilts them a little (the planes' work to undo)


# --------------------------------------------------------------------------- 3-4. the plane searches


def test_interior_planes_and_the_distance_neighbourhood() -> None:
    """N = 3, sigma = 2 on [0, 1]: planes at 1/4, 1/2, 3/4 (delta 1/4), neighbourhoods |d| < 1/8; the densest wins."""
    s = np.concatenate([np.linspace(0, 1, 101), np.full(40, 0.7)])  # a heap near the third plane
    at, delta = direction._plane_offsets(s, 3, "interior")
    np.testing.assert_allclose(at, [0.25, 0.5, 0.75])
    assert delta == pytest.approx(0.25)
    pts = np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=1)
    mask = direction._densest_plane(pts, np.array([1.0, 0, 0]), 3, 2.0)
    assert set(np.round(s[mask], 6)) <= set(np.round(s[np.abs(s - 0.75) < 0.125], 6)) and mask[-40:].all()
    slab = direction._densest_plane(pts, np.array([1.0, 0, 0]), 3, 2.0, width="slab")
    assert np.abs(s[slab] - 0.75).max() < 0.0625 and slab[-40:].all()


def test_span_planes_include_the_outermost_ones() -> None:
    s = np.linspace(0, 1, 101)
    at, delta = direction._plane_offsets(s, 3, "span")
    np.testing.assert_allclose(at, [0.0, 0.5, 1.0])
    assert delta == pytest.approx(0.5)
    at, delta = direction._plane_offsets(s, 1, "span")
    np.testing.assert_allclose(at, [0.5])
    pts = np.stack([np.concatenate([s, np.full(30, 0.02)]), np.zeros(131), np.zeros(131)], axis=1)
    mask = direction._densest_plane(pts, np.array([1.0, 0, 0]), 3, 2.0, planes="span")
    assert pts[mask, 0].max() < 0.25  # the end plane at 0 holds the heap
    assert not direction._densest_plane(pts, np.array([1.0, 0, 0]), 3, 2.0)[-30:].any()  # interior: no plane there


def test_a_tie_goes_to_the_first_plane_along_the_normal() -> None:
    s = np.array([0.0, 0.3, 0.35, 0.65, 0.7, 1.0])
    pts = np.stack([s, np.zeros(6), np.zeros(6)], axis=1)
    mask = direction._densest_plane(pts, np.array([1.0, 0, 0]), 2, 2.0)  # planes 1/3, 2/3: two points each
    assert mask.tolist() == [False, True, True, False, False, False]


def test_the_plane_searches_pick_the_finger(hand: Hand) -> None:
    """H1: the slice across the knuckles through the finger; H2: its part at the finger's height; both hold the finger."""
    _, _, vecs = direction._axes(hand.points)
    m1 = direction._densest_plane(hand.points, vecs[:, 1], 3, 2.0)
    h1 = hand.local(hand.points[m1])
    assert np.abs(h1[:, 1]).max() < 0.0105  # the middle plane's slab |y| < delta / sigma = 0.01, the finger's
    assert m1[hand.n_palm :].all() and m1[: hand.n_palm].mean() < 0.3
    _, part = direction._thesis(hand.points, hand.behind, DirectionConfig())
    loc = hand.local(part)
    assert (loc[:, 2] > -0.001).all()  # H2: the half of H1 at the finger's height (the finger sits above the middle)
    assert (loc[:, 0] > 0).sum() >= 0.5 * (hand.local(hand.finger)[:, 2] > 0).sum()  # the finger is in H2


def test_independent_search_intersects_the_two_neighbourhoods(hand: Hand) -> None:
    _, _, vecs = direction._axes(hand.points)
    m1 = direction._densest_plane(hand.points, vecs[:, 1], 3, 2.0)
    m2 = direction._densest_plane(hand.points, vecs[:, 2], 2, 2.0)
    _, part = direction._thesis(hand.points, hand.behind, _cfg(search="independent"))
    np.testing.assert_array_equal(part, hand.points[m1 & m2])


def test_too_small_a_pointing_part_falls_back_to_h1() -> None:
    pts = np.array([[0.0, 0, 1], [0.1, 0, 1], [0.2, 0.001, 1], [0.3, 0, 1.001], [0.05, 0.04, 1], [0.15, -0.04, 1.0]])
    out = direction._thesis(pts, None, DirectionConfig())
    assert out is not None and len(out[1]) >= 3


# --------------------------------------------------------------------------- 5. v_pd


def test_v_pd_is_the_pointing_parts_principal_axis_along_the_finger(hand: Hand) -> None:
    d, part = direction._thesis(hand.points, hand.behind, DirectionConfig())
    assert _deg(d, hand.axis) < 3.0
    v = direction._principal(part)
    assert abs(d @ v) == pytest.approx(1.0)


def test_offset_axis_runs_from_the_hand_centre_to_the_pointing_part(hand: Hand) -> None:
    d, part = direction._thesis(hand.points, hand.behind, _cfg(axis="offset"))
    off = part.mean(axis=0) - hand.points.mean(axis=0)
    assert abs(d @ off / np.linalg.norm(off)) == pytest.approx(1.0)


# --------------------------------------------------------------------------- 6. the sign of v_pd


def test_human_sign_points_away_from_the_human_centre(hand: Hand) -> None:
    d, _ = direction._thesis(hand.points, hand.behind, DirectionConfig())
    assert d @ hand.axis > 0.99
    in_front = hand.cam(np.array([0.6, 0.0, 0.0]))  # a human centre ahead of the finger: the rule turns the line
    d, _ = direction._thesis(hand.points, in_front, DirectionConfig())
    assert d @ hand.axis < -0.99


def test_human_sign_is_the_positive_angle_rule_not_the_line_through_the_human(hand: Hand) -> None:
    """Only the angle with (hand centre - human centre) counts: a human centre far to the side and a little behind."""
    side = hand.cam(np.array([-0.2, -0.8, 0.3]))
    d, _ = direction._thesis(hand.points, side, DirectionConfig())
    u = hand.points.mean(axis=0) - side
    assert d @ u > 0 and d @ hand.axis > 0.99


def test_arm_sign_points_away_from_the_forearm_whatever_the_human_centre(hand: Hand) -> None:
    in_front = hand.cam(np.array([0.6, 0.0, 0.0]))
    out = direction.run(hand.segment(), in_front, _cfg(sign="arm"))
    assert out.ray.direction @ hand.axis > 0.99
    no_arm = HandSegment(found=True, points=hand.points, pixels=np.zeros((len(hand.points), 2), np.int32))
    assert direction.run(no_arm, in_front, _cfg(sign="arm")).ray.direction @ hand.axis < -0.99  # falls back to "human"


def test_part_and_extent_signs_point_to_the_finger(hand: Hand) -> None:
    in_front = hand.cam(np.array([0.6, 0.0, 0.0]))
    for rule in ("part", "extent"):
        d, _ = direction._thesis(hand.points, in_front, _cfg(sign=rule))
        assert d @ hand.axis > 0.99, rule


def test_without_a_human_centre_the_line_points_where_the_segment_sticks_out(hand: Hand) -> None:
    d, _ = direction._thesis(hand.points, None, DirectionConfig())
    assert d @ hand.axis > 0.99


# --------------------------------------------------------------------------- 7. o_pd


def test_o_pd_is_the_pointing_parts_point_at_the_fingertip_end(hand: Hand) -> None:
    out = direction.run(hand.segment(), hand.behind, DirectionConfig())
    o = out.ray.origin
    assert any(np.array_equal(o, p) for p in out.pointing_points)  # a point of H2
    assert float(o @ out.ray.direction) == pytest.approx(float((out.pointing_points @ out.ray.direction).max()))
    assert hand.local(o[None])[0, 0] > FINGER_LEN - 0.01  # at the fingertip
    assert _deg(out.p1 - out.p2, out.ray.direction) < 1e-6


def test_the_default_reading_is_the_method_as_it_was() -> None:
    """The audit changed no default: the thesis method gives what it gave before ThesisReading (a reimplementation)."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        pts = rng.normal(size=(300, 3)) * [0.06, 0.03, 0.01] @ _rotation(int(rng.integers(100))).T + [0, 0, 1.5]
        human = rng.normal(size=3) * 0.4 + [0, 0, 1.8]
        _, _, vecs = direction._axes(pts)

        def dense(p: np.ndarray, v: np.ndarray, n: int) -> np.ndarray:
            s = p @ v
            delta = (s.max() - s.min()) / (n + 1)
            near = np.abs(s[None] - (s.min() + delta * np.arange(1, n + 1))[:, None]) < delta / 2.0
            return near[int(np.argmax(near.sum(axis=1)))]

        h1 = pts[dense(pts, vecs[:, 1], 3)]
        h2 = h1[dense(h1, vecs[:, 2], 2)]
        old = direction._sign(direction._principal(h2), pts, human)
        new, part = direction._thesis(pts, human, DirectionConfig())
        np.testing.assert_allclose(new, old)
        np.testing.assert_array_equal(part, h2)


# --------------------------------------------------------------------------- the thesis sampler preset


def test_thesis_preset_says_what_the_thesis_recorded() -> None:
    from pointcog.types import BANDS
    from sim.scene.sampler import SAMPLER_PRESETS

    p = SAMPLER_PRESETS["thesis"]
    assert p.bands == ("close", "mid", "far") and p.band_weights == (41.0, 169.0, 77.0)
    assert BANDS == {"close": (0.5, 1.0), "mid": (1.0, 1.7), "far": (1.7, 4.5)}  # Table 2.6
    assert (p.profile, p.pointing_ratio, p.facing_share, p.facing_deg, p.body) == ("kinect-8bit", 1.0, 1.0, 60.0, "anny")
    assert p.wrist_deviation_max_deg > 0 and set(p.pointing_gestures) == {"point", "point-thumb-out"}


def test_thesis_preset_draws_the_band_mix() -> None:
    from sim.rng import stream
    from sim.scene.sampler import SAMPLER_PRESETS, draw_band

    p = SAMPLER_PRESETS["thesis"]
    drawn = [draw_band(stream(2600, "test", i), p) for i in range(2870)]
    counts = np.array([drawn.count(b) for b in p.bands]) / len(drawn)
    np.testing.assert_allclose(counts, np.array([41, 169, 77]) / 287, atol=0.025)


def test_thesis_preset_scenes_face_the_robot_with_the_hand_in_its_band() -> None:
    from pointcog.types import band_of
    from sim.scene.sampler import SAMPLER_PRESETS, camera_pose, predicted_hand_distance, sample_scene

    for i, band in enumerate(("close", "mid", "far")):
        scene = sample_scene(2600, i, SAMPLER_PRESETS["thesis"], band=band)
        h, c = scene.human, camera_pose(scene.robot)[:3, 3]
        assert band_of(predicted_hand_distance(scene)) == band and h.gesture in ("point", "point-thumb-out")
        bearing = math.degrees(math.atan2(c[1] - h.y, c[0] - h.x)) - h.yaw_deg
        assert abs((bearing + 180) % 360 - 180) <= 60 + 1e-6  # the camera within 60 deg of the person's heading
        assert scene.sensor.profile == "kinect-8bit"
