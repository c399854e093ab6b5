"""pointcog.direction: thesis, pca and arm-axis pointing directions."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pointcog import direction, segment
from pointcog.direction import DirectionConfig, FingerConfig, FingerPlusConfig, ImageFingerConfig
from pointcog.segment import HandSegment

#: "finger+" without the tilt correction towards the camera (the tests that measure the other steps alone)
UNTILTED = FingerPlusConfig(tilt_bias_deg=0.0, tilt_bias_z2=0.0)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _synthetic_hand(rng, axis):
    """Palm box (9 x 8 x 3 cm) with a finger cylinder (8 cm, r 0.8 cm) along ``axis``, and a
    forearm cylinder behind the palm, all noisy (1 mm); returns (hand points, arm points)."""
    a = _unit(axis)
    b = _unit(np.cross(a, [0.0, 0.0, 1.0]))
    c = np.cross(a, b)
    R = np.stack([a, b, c], axis=1)  # local x = pointing axis
    palm = rng.uniform([-0.045, -0.04, -0.015], [0.045, 0.04, 0.015], (1500, 3))
    t = rng.uniform(0.045, 0.125, 600)
    th = rng.uniform(0, 2 * np.pi, 600)
    finger = np.stack([t, 0.008 * np.cos(th), 0.008 * np.sin(th)], axis=1)
    t = rng.uniform(-0.3, -0.045, 800)
    th = rng.uniform(0, 2 * np.pi, 800)
    arm = np.stack([t, 0.03 * np.cos(th), 0.03 * np.sin(th)], axis=1)
    centre = np.array([0.1, -0.05, 1.2])
    hand = np.vstack([palm, finger]) @ R.T + centre + rng.normal(0, 0.001, (2100, 3))
    return hand, arm @ R.T + centre + rng.normal(0, 0.001, (800, 3)), centre - 0.4 * a


def _seg(points, arm=None):
    return HandSegment(
        found=True, points=points, pixels=np.zeros((len(points), 2), np.int32), arm_points=np.zeros((0, 3)) if arm is None else arm
    )


@pytest.mark.parametrize("axis", [(1, 0.3, -0.5), (-0.4, 1, 0.6), (0.2, -0.3, -1)])
@pytest.mark.parametrize("method", ["thesis", "arm-axis", "finger"])
def test_synthetic_finger_direction_within_3_deg(rng, axis, method):
    hand, arm, human = _synthetic_hand(rng, axis)
    # The thesis method reads the finger from the hand alone: give it the finger-on-palm cloud
    # without the forearm; ours uses the forearm continuation.
    r = direction.run(_seg(hand, arm), human, DirectionConfig(method=method))
    assert r.found and r.method == method
    err = math.degrees(math.acos(np.clip(r.ray.direction @ _unit(axis), -1, 1)))
    assert err < 3.0, err
    # origin: the pointing-part point furthest along the ray; p1 ahead of p2 on the line
    assert np.allclose(r.ray.origin, r.pointing_points[np.argmax(r.pointing_points @ r.ray.direction)])
    assert (r.p1 - r.p2) @ r.ray.direction > 0
    assert np.linalg.norm(np.cross(r.p1 - r.p2, r.ray.direction)) < 1e-9


def _bent_hand(rng, axis, bend_deg):
    """Forearm + fist along ``axis``; the finger (7 cm, r 0.8 cm) leaves the fist bent by bend_deg
    (wrist deviation): the finger direction is not the arm's. Returns (hand, arm, finger axis)."""
    a = _unit(axis)
    b = _unit(np.cross(a, [0.0, 0.0, 1.0]))
    c = np.cross(a, b)
    f = math.cos(math.radians(bend_deg)) * a + math.sin(math.radians(bend_deg)) * b
    g = np.cross(f, c)
    fist = rng.uniform([-0.04, -0.04, -0.02], [0.04, 0.04, 0.02], (1500, 3)) @ np.stack([a, b, c])
    t = rng.uniform(0.0, 0.07, 500)
    th = rng.uniform(0, 2 * np.pi, 500)
    tip0 = 0.04 * a + 0.02 * b
    finger = tip0 + t[:, None] * f + 0.008 * (np.cos(th)[:, None] * g + np.sin(th)[:, None] * c)
    t = rng.uniform(-0.3, -0.045, 800)
    th = rng.uniform(0, 2 * np.pi, 800)
    arm = t[:, None] * a + 0.03 * (np.cos(th)[:, None] * b + np.sin(th)[:, None] * c)
    centre = np.array([0.1, -0.05, 1.2])
    noise = lambda n: rng.normal(0, 0.001, (n, 3))  # noqa: E731
    return np.vstack([fist, finger]) + centre + noise(2000), arm + centre + noise(800), f


@pytest.mark.parametrize("axis", [(1, 0.3, -0.5), (0.2, -0.3, -1)])
def test_finger_follows_a_bent_finger_where_the_arm_axis_cannot(rng, axis):
    hand, arm, f = _bent_hand(rng, axis, 20.0)
    err = {}
    for m in ("arm-axis", "finger"):
        r = direction.run(_seg(hand, arm), None, DirectionConfig(method=m))
        err[m] = math.degrees(math.acos(np.clip(r.ray.direction @ f, -1, 1)))
    assert err["finger"] < 3.0 and err["arm-axis"] > 8.0, err


def test_finger_falls_back_to_the_arm_axis_without_a_finger(rng):
    hand, arm, _ = _bent_hand(rng, (1, 0.3, -0.5), 20.0)
    fist = hand[:1500]  # no finger: the tip search finds no thin line
    a = direction.run(_seg(fist, arm), None, DirectionConfig(method="arm-axis"))
    f = direction.run(_seg(fist, arm), None, DirectionConfig(method="finger"))
    assert f.found and np.allclose(a.ray.direction, f.ray.direction)


def test_finger_at_the_other_end_when_the_arm_is_a_few_stray_points(rng):
    hand, _, f = _bent_hand(rng, (1, 0.3, -0.5), 10.0)
    tip = hand[np.argmax(hand @ f)]
    stray = tip + 0.02 * f + rng.normal(0, 0.003, (8, 3))  # 8 pixels just past the fingertip
    on = direction.run(_seg(hand, stray), None, DirectionConfig(method="finger"))
    off = direction.run(_seg(hand, stray), None, DirectionConfig(method="finger", finger=FingerConfig(other_end=0.0)))
    err = lambda r: math.degrees(math.acos(np.clip(r.ray.direction @ f, -1, 1)))  # noqa: E731
    assert err(on) < 5.0 and err(off) > 90.0, (err(on), err(off))


def test_sign_follows_the_human_centre(rng):
    hand, _, human = _synthetic_hand(rng, (1, 0, 0))
    fwd = direction.run(_seg(hand), human, DirectionConfig(method="pca"))
    back = direction.run(_seg(hand), hand.mean(0) + (hand.mean(0) - human), DirectionConfig(method="pca"))
    assert fwd.ray.direction @ back.ray.direction < -0.99


def test_deterministic(rng):
    hand, arm, human = _synthetic_hand(rng, (1, 1, 0))
    a = direction.run(_seg(hand, arm), human)
    b = direction.run(_seg(hand, arm), human)
    assert np.array_equal(a.ray.origin, b.ray.origin) and np.array_equal(a.ray.direction, b.ray.direction)


@pytest.mark.parametrize("method", direction.METHODS)
def test_degenerate_segments(method):
    cfg = DirectionConfig(method=method)
    for pts in (
        np.zeros((0, 3)),
        np.array([[0, 0, 1.0]]),
        np.array([[0, 0, 1.0], [0.01, 0, 1]]),
        np.tile([[0.0, 0.0, 1.0]], (20, 1)),
        np.stack([np.linspace(0, 0.1, 30), np.zeros(30), np.ones(30)], 1),  # collinear
        np.full((20, 3), np.nan),
    ):
        r = direction.run(_seg(pts), np.zeros(3), cfg)
        assert not r.found and r.reason and r.ray is None
    r = direction.run(HandSegment(found=False, reason="no valid depth"), None, cfg)
    assert not r.found and "no valid depth" in r.reason


def test_human_centre_degenerate():
    from pointcog.types import Intrinsics, RGBDFrame

    f = RGBDFrame(np.zeros((120, 160, 3), np.uint8), np.full((120, 160), np.nan, np.float32), Intrinsics.kinect_v1(160, 120))
    assert direction.human_center(f, (10, 10, 100, 100)) is None
    assert direction.human_center(f, (500, 500, 600, 600)) is None
    assert direction.human_center(f, None) is None
    g = RGBDFrame(f.rgb, np.full((120, 160), 2.0, np.float32), f.intrinsics)
    c = direction.human_center(g, (0, 0, 159, 119))
    assert np.allclose(c, [0, 0, 2.0], atol=1e-6)


@pytest.mark.parametrize(
    "name,method",
    [("close", "finger"), ("close", "finger+"), ("mid", "arm-axis"), ("far", "arm-axis"), ("mid", "finger+"), ("far", "finger+")],
)
def test_rendered_direction_error_under_12_deg(name, method):
    """The geometric methods on the shipped scenes. In the close scene the Anny person points across the
    body with a dark sleeve before dark trousers, and the forearm the arm axis needs is hardly in the hand
    box (arm-axis 39.9 deg there, finger 6.1, finger+ 8.6): the finger methods are measured instead."""
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    with Simulation(load_scene(f"scenes/{name}.yaml")) as s:
        f = s.render()
    seg = segment.run(f.frame, f.truth.hand_box)
    centre = direction.human_center(f.frame, f.truth.human_box)
    r = direction.run(seg, centre, DirectionConfig(method=method))
    assert r.found
    err = math.degrees(math.acos(np.clip(r.ray.direction @ f.truth.ray_camera.direction, -1, 1)))
    assert err < 12.0, err


def test_arm_axis_without_forearm_keeps_a_direction(rng):
    """No arm points at all: arm-axis falls back to the tip line and still gives a finite unit ray."""
    hand, _, human = _synthetic_hand(rng, (1, 0.2, -0.3))
    r = direction.run(_seg(hand), human, DirectionConfig(method="arm-axis"))
    assert r.found and np.isclose(np.linalg.norm(r.ray.direction), 1.0)
    err = math.degrees(math.acos(np.clip(r.ray.direction @ _unit((1, 0.2, -0.3)), -1, 1)))
    assert err < 10.0, err


def _image_grid(z: float):
    """The Kinect's 640x480 intrinsics and every pixel's metric (x, y) on the plane at depth ``z``."""
    from pointcog.types import Intrinsics

    k = Intrinsics.kinect_v1(640, 480)
    v, u = np.mgrid[0:480, 0:640]
    return k, (u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z


def _flat_segment(k, x, y, z: float, skin: np.ndarray, with_depth: np.ndarray, arm: np.ndarray, dz=None) -> HandSegment:
    """A hand segment on the plane at depth ``z``: ``skin`` pixels coloured as skin on a blue background, the
    ``with_depth`` pixels (a part of them) in the depth image and the 3D points (their depth plus ``dz(points)``,
    when given); its box is the skin's."""
    rgb = np.full((480, 640, 3), (90, 140, 200), np.uint8)
    rgb[skin] = (200, 150, 110)
    depth = np.where(with_depth, z, 0.0).astype(np.float32)
    pv, pu = np.nonzero(with_depth)
    pts = np.stack([x[pv, pu], y[pv, pu], np.full(len(pv), z)], axis=1)
    if dz is not None:
        pts[:, 2] += dz(pts)
    hv, hu = np.nonzero(skin)
    box = (int(hu.min()), int(hv.min()), int(hu.max()) + 1, int(hv.max()) + 1)
    return HandSegment(
        found=True,
        points=pts,
        pixels=np.stack([pu, pv], axis=1).astype(np.int32),
        arm_points=arm,
        rgb=rgb,
        depth=depth,
        intrinsics=k,
        box=box,
    )


def _image_hand(in_plane_deg: float):
    """A flat hand 2 m in front of the camera: palm (9 x 8 cm) with depth, an 8 cm finger along +x seen
    only in the colour image (no depth, as in the Kinect's far band), and a forearm whose axis is turned
    ``in_plane_deg`` in the image plane away from the finger (wrist deviation)."""
    z = 2.0
    k, x, y = _image_grid(z)
    palm = (np.abs(x) <= 0.045) & (np.abs(y) <= 0.04)
    finger = (x > 0.045) & (x <= 0.125) & (np.abs(y) <= 0.008)
    a = np.array([math.cos(math.radians(in_plane_deg)), math.sin(math.radians(in_plane_deg)), 0.0])
    t = np.linspace(0.06, 0.3, 200)
    arm = -t[:, None] * a + np.array([0.0, 0.0, z])
    return _flat_segment(k, x, y, z, palm | finger, palm, arm), np.array([0.0, 0.3, z + 0.3])


def test_finger_plus_turns_the_arm_axis_onto_the_finger_seen_in_colour():
    seg, human = _image_hand(18.0)
    truth = np.array([1.0, 0.0, 0.0])
    e = {}
    for m in ("finger", "finger+"):
        r = direction.run(seg, human, DirectionConfig(method=m))
        assert r.found and np.isclose(np.linalg.norm(r.ray.direction), 1.0)
        e[m] = math.degrees(math.acos(np.clip(r.ray.direction @ truth, -1, 1)))
    assert e["finger"] > 12.0, e  # the depth has no finger: the arm axis
    assert e["finger+"] < 4.0, e


def test_finger_plus_without_colour_is_finger(rng):
    hand, arm, human = _synthetic_hand(rng, (1, 0.3, -0.5))
    a = direction.run(_seg(hand, arm[:3]), human, DirectionConfig(method="finger"))
    b = direction.run(_seg(hand, arm[:3]), human, DirectionConfig(method="finger+", plus=UNTILTED))
    assert np.allclose(a.ray.direction, b.ray.direction)
    # with the tilt-bias correction on: the same line turned towards the camera by 1.25 + 0.2 z^2 deg
    c = direction.run(_seg(hand, arm[:3]), human, DirectionConfig(method="finger+"))
    assert np.allclose(c.ray.direction, direction._untilt(a.ray.direction, hand, DirectionConfig()))


@pytest.mark.parametrize("tilt_deg", [-60.0, -10.0, 0.0, 25.0, 80.0])
def test_untilt_turns_towards_the_camera_keeping_the_image_direction(tilt_deg):
    """A hand 3 m straight ahead (line of sight +z): a direction at ``tilt_deg`` out of the image plane
    (positive: away from the camera) comes back at tilt_deg - (1.25 + 0.2 * 9) = tilt_deg - 3.05 deg,
    its image direction (x, y) unchanged; 0 bias leaves it as it was."""
    rng = np.random.default_rng(3)
    pts = rng.normal(0, 0.02, (200, 3)) * [1, 1, 0] + [0, 0, 3.0]
    az = math.radians(35.0)
    t = math.radians(tilt_deg)
    d = np.array([math.cos(t) * math.cos(az), math.cos(t) * math.sin(az), math.sin(t)])
    out = direction._untilt(d, pts, DirectionConfig())
    c = pts.mean(axis=0) / np.linalg.norm(pts.mean(axis=0))
    assert np.isclose(np.linalg.norm(out), 1.0)
    assert math.degrees(math.asin(out @ c)) == pytest.approx(tilt_deg - 3.05, abs=0.05)
    assert math.degrees(math.atan2(out[1], out[0])) == pytest.approx(35.0, abs=0.1)
    same = direction._untilt(d, pts, DirectionConfig(plus=UNTILTED))
    assert np.allclose(same, d)
    # straight at the camera stays there (no image direction to keep)
    assert np.allclose(direction._untilt(-c, pts, DirectionConfig()), -c)


def _finger_only_depth_hand():
    """A hand 2 m away whose depth holds only its finger (8 cm along +x, as behind a projector shadow or
    on dark skin): palm (12 x 8 cm, x in [-7.5, 4.5] cm) seen in colour only, no arm points, and a human
    centre on the finger's side, so that the thesis sign rule picks the wrong end (-x)."""
    z = 2.0
    k, x, y = _image_grid(z)
    palm = (x >= -0.075) & (x <= 0.045) & (np.abs(y) <= 0.04)
    finger = (x > 0.045) & (x <= 0.125) & (np.abs(y) <= 0.008)
    texture = lambda p: 0.002 * np.cos(7 * np.arange(len(p)))  # noqa: E731  a little depth texture (not collinear)
    seg = _flat_segment(k, x, y, z, palm | finger, finger, np.zeros((0, 3)), dz=texture)
    return seg, np.array([0.6, 0.0, z])


def test_finger_plus_signs_a_weak_arm_hand_by_its_skin():
    seg, human = _finger_only_depth_hand()
    truth = np.array([1.0, 0.0, 0.0])
    err = lambda r: math.degrees(math.acos(np.clip(r.ray.direction @ truth, -1, 1)))
    off = direction.run(seg, human, DirectionConfig(method="finger+", plus=FingerPlusConfig(skin_sign_min=0.0)))
    assert off.found and err(off) > 170.0  # the human centre's end: backwards
    on = direction.run(seg, human, DirectionConfig(method="finger+"))
    assert on.found and err(on) < 2.5, err(on)  # flipped: away from the fist; 2.05 deg is the tilt-bias turn
    # the check itself: backwards (into the palm) is flipped, forwards is kept
    skin = direction._skin_pixels(seg, seg.points, DirectionConfig())
    assert direction._skin_sign(-truth, seg.points, skin, seg, DirectionConfig()) @ truth > 0.99
    assert direction._skin_sign(truth, seg.points, skin, seg, DirectionConfig()) @ truth > 0.99


def _foreshortened_hand(arm_turn_deg: float, z: float = 1.2):
    """A hand ``z`` m away whose finger points 60 deg away from the camera, seen in colour as a short stub
    (8 cm * cos 60 = 4 cm beyond the palm, 3 cm wide, a rounded end: too thick for the thin-finger tests) at the end of a palm disc
    (r 4 cm) that has depth; the forearm leaves the palm opposite the finger in the image, turned
    ``arm_turn_deg`` in the image from it (wrist deviation), with the finger's tilt. Finger along +x in
    the image; returns (segment, human centre, true direction)."""
    k, x, y = _image_grid(z)
    palm = x * x + y * y <= 0.04**2
    stub = ((x > 0.0) & (x <= 0.08) & (np.abs(y) <= 0.015)) | ((x - 0.08) ** 2 + y * y <= 0.015**2)
    rounded = lambda p: 0.004 * (p[:, 0] ** 2 + p[:, 1] ** 2) / 0.04**2  # noqa: E731  a rounded palm
    t60 = math.radians(60.0)
    truth = np.array([math.cos(t60), 0.0, math.sin(t60)])
    turn = math.radians(arm_turn_deg)
    a = np.array([math.cos(t60) * math.cos(turn), math.cos(t60) * math.sin(turn), math.sin(t60)])
    s = np.linspace(0.07, 0.3, 200)
    arm = -s[:, None] * a + np.array([0.0, 0.0, z])
    return _flat_segment(k, x, y, z, palm | stub, palm, arm, dz=rounded), np.array([0.0, 0.3, z + 0.3]), truth


@pytest.mark.parametrize("z", [1.2, 3.0])
def test_finger_plus_turns_a_foreshortened_finger_towards_the_hand_line(z):
    seg, human, truth = _foreshortened_hand(15.0, z=z)
    err = lambda r: math.degrees(math.acos(np.clip(r.ray.direction @ truth, -1, 1)))
    plain = direction.run(seg, human, DirectionConfig(method="finger"))
    assert plain.found and err(plain) > 6.0  # the arm axis: the wrist deviation (7.4 deg at this tilt)
    off = direction.run(seg, human, DirectionConfig(method="finger+", plus=replace(UNTILTED, hand_line_depth=0.0)))
    assert np.allclose(off.ray.direction, plain.ray.direction)  # no thin finger in colour either
    # the hand line on its own (weight ~1 at this depth): the image line from the skin's centroid to its
    # tip, off by the tip's offset on the rounded end (outermost pixels along the arm's image direction,
    # 15 deg off: ~2.7 deg in the image)
    line = direction.run(seg, human, DirectionConfig(method="finger+", plus=replace(UNTILTED, hand_line_depth=100.0)))
    assert err(line) < 2.0, err(line)
    # by default the two are mixed, the hand line weighted 1 / (1 + (z / 2.5)^2): 0.81 at 1.2 m, 0.41 at 3 m
    on = direction.run(seg, human, DirectionConfig(method="finger+", plus=UNTILTED))
    w = 1.0 / (1.0 + (z / 2.5) ** 2)
    assert err(on) == pytest.approx((1 - w) * err(plain) + w * err(line), abs=0.3)


def _noisy_depth_finger_hand(seed: int, z: float = 1.4, sigma: float = 0.006):
    """Palm (9 x 8 cm) and an 8 cm finger along +x, both with depth (axial noise ``sigma``, seeded) and the
    same skin colour, a forearm along -x: the depth finger is found, its image direction a little off."""
    k, x, y = _image_grid(z)
    hand = ((np.abs(x) <= 0.045) & (np.abs(y) <= 0.04)) | ((x > 0.045) & (x <= 0.125) & (np.abs(y) <= 0.008))
    rgb = np.full((480, 640, 3), (90, 140, 200), np.uint8)
    rgb[hand] = (200, 150, 110)
    depth = np.where(hand, z + np.random.default_rng(seed).normal(0, sigma, hand.shape), 0.0).astype(np.float32)
    pv, pu = np.nonzero(hand)
    zz = depth[pv, pu].astype(np.float64)
    pts = np.stack([(pu - k.cx) / k.fx * zz, (pv - k.cy) / k.fy * zz, zz], axis=1)
    arm = -np.linspace(0.06, 0.3, 200)[:, None] * np.array([1.0, 0.0, 0.0]) + np.array([0.0, 0.0, z])
    box = (int(pu.min()), int(pv.min()), int(pu.max()) + 1, int(pv.max()) + 1)
    return HandSegment(
        found=True,
        points=pts,
        pixels=np.stack([pu, pv], axis=1).astype(np.int32),
        arm_points=arm,
        rgb=rgb,
        depth=depth,
        intrinsics=k,
        box=box,
    )


def test_finger_plus_refines_the_depth_finger_with_the_colour_finger_line():
    seg = _noisy_depth_finger_hand(3)
    truth = np.array([1.0, 0.0, 0.0])
    untilted = DirectionConfig(method="finger+", plus=UNTILTED)
    off = direction.run(seg, None, replace(untilted, image=ImageFingerConfig(refine_gate_deg=0.0))).ray.direction
    on = direction.run(seg, None, untilted).ray.direction
    in_image = lambda d: abs(math.degrees(math.atan2(d[1], d[0])))  # the finger lies along +x in the image
    err = lambda d: math.degrees(math.acos(np.clip(d @ truth, -1, 1)))
    assert in_image(off) > 0.5  # the noisy depth line: ~0.96 deg off in the image
    assert in_image(on) < 0.05  # onto the colour finger's line; only the depth's tilt error is left
    assert err(on) < err(off) and err(on) < 0.5, (err(on), err(off))
