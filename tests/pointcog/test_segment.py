"""pointcog.segment: Eq. 2.2/2.3 density segmentation on the grid, and the hand segment."""

from __future__ import annotations

import numpy as np
import pytest

from pointcog import segment
from pointcog.segment import SegmentConfig, segment_grid
from pointcog.types import Intrinsics, RGBDFrame

K = Intrinsics.kinect_v1(160, 120)


def _frame(depth: np.ndarray, rgb: np.ndarray | None = None) -> RGBDFrame:
    h, w = depth.shape
    if rgb is None:
        rgb = np.full((h, w, 3), 128, dtype=np.uint8)
    return RGBDFrame(rgb, depth.astype(np.float32), Intrinsics.kinect_v1(w, h) if (h, w) != (120, 160) else K)


def test_two_separated_boxes_give_two_segments(rng):
    depth = np.zeros((120, 160), np.float32)
    depth[20:60, 20:60] = 1.0 + rng.normal(0, 0.002, (40, 40))
    depth[60:100, 90:140] = 1.6 + rng.normal(0, 0.002, (40, 50))
    lab = segment_grid(depth, np.full((120, 160, 3), 100, np.uint8), K)
    assert lab.max() == 1
    a, b = lab[40, 40], lab[80, 110]
    assert a >= 0 and b >= 0 and a != b
    assert (lab[20:60, 20:60] == a).mean() > 0.99 and (lab[60:100, 90:140] == b).mean() > 0.99
    assert (lab[depth == 0] == -1).all()
    assert np.bincount(lab[lab >= 0])[0] == 2000  # label 0 is the largest


def test_depth_step_splits_segments():
    depth = np.full((120, 160), 1.0, np.float32)
    depth[:, 80:] = 1.2  # 20 cm step: d >> tau_p2
    lab = segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K)
    assert lab[60, 40] != lab[60, 120] and lab.max() == 1


def _two_halves(step: float, colours: bool) -> np.ndarray:
    depth = np.full((40, 40), 1.0, np.float32)
    depth[:, 20:] += step
    rgb = np.zeros((40, 40, 3), np.uint8)
    rgb[:] = (200, 40, 40)
    if colours:
        rgb[:, 20:] = (20, 20, 20)  # HSV distance to the red: |(0, 0.8, 0.7)| > tau_hsv
    kk = Intrinsics(fx=589.3, fy=589.3, cx=19.5, cy=19.5, width=40, height=40)
    return segment_grid(depth, rgb, kk)


def test_colour_matters_only_between_tau_p1_and_tau_p2():
    # Equal depth: every grid neighbour within tau_p1 joins whatever its colour.
    assert _two_halves(0.0, colours=True).max() == 0
    # A 4.5 cm step puts horizontal neighbours at d = 1/9 + 0.9^2 = 0.92, in (tau_p1, tau_p2]:
    # joined when the colours agree, split when they differ by more than tau_hsv.
    assert _two_halves(0.045, colours=False).max() == 0
    lab = _two_halves(0.045, colours=True)
    assert lab.max() == 1 and lab[20, 5] != lab[20, 35]
    # Beyond tau_p2 colour cannot join them.
    assert _two_halves(0.06, colours=False).max() == 1


def test_isolated_point_is_noise_and_core_needs_more_than_m1():
    depth = np.zeros((120, 160), np.float32)
    depth[60, 80] = 1.0  # alone
    depth[10:30, 10:30] = 1.0
    lab = segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K)
    assert lab[60, 80] == -1
    assert lab[20, 20] == 0
    # With M1 above the largest possible neighbour count nothing is a core point.
    assert (segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K, SegmentConfig(m1=40)) == -1).all()


def test_region_and_mask_limit_the_segmentation():
    depth = np.full((120, 160), 1.0, np.float32)
    lab = segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K, region=(10, 10, 49, 39))
    assert (lab[10:40, 10:50] >= 0).all() and (lab[:10] == -1).all() and (lab[:, 50:] == -1).all()
    mask = np.zeros((120, 160), bool)
    mask[:, :40] = True
    lab = segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K, mask=mask)
    assert (lab[:, 40:] == -1).all() and (lab[5:-5, 5:35] == 0).all()


def test_range_limits():
    depth = np.full((120, 160), 0.3, np.float32)
    assert (segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K) == -1).all()
    depth[:] = 6.0
    assert (segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K) == -1).all()


def test_exact_angles_agree_with_grid_near_the_centre(rng):
    depth = np.zeros((120, 160), np.float32)
    depth[30:90, 40:120] = 1.2 + rng.normal(0, 0.002, (60, 80))
    a = segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K)
    b = segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K, SegmentConfig(angles="exact"))
    assert a.max() == b.max() == 0 and ((a >= 0) == (b >= 0)).mean() > 0.99


@pytest.mark.parametrize("value", [0.0, np.nan, np.inf])
def test_degenerate_depth_never_raises(value):
    depth = np.full((120, 160), value, np.float32)
    assert (segment_grid(depth, np.zeros((120, 160, 3), np.uint8), K) == -1).all()
    r = segment.run(_frame(depth), (10, 10, 50, 50))
    assert not r.found and r.reason


def test_tiny_frames_and_boxes():
    one = RGBDFrame(np.zeros((1, 1, 3), np.uint8), np.ones((1, 1), np.float32), Intrinsics.kinect_v1(1, 1))
    assert (segment_grid(one.depth, one.rgb, one.intrinsics) == -1).all()
    assert not segment.run(one, (0, 0, 0, 0)).found
    f = _frame(np.full((120, 160), 1.0, np.float32))
    for box in [(200, 200, 300, 300), (-50, -50, -10, -10), None, (np.nan, 0, 10, 10)]:
        r = segment.run(f, box)
        assert not r.found and r.reason
    r = segment.run(f, (150, 100, 400, 400))  # at the border: clipped, still fine
    assert r.found and (r.pixels[:, 0] >= 150).all()


def test_hand_segment_prefers_the_near_object():
    depth = np.full((120, 160), 2.5, np.float32)  # wall
    depth[40:70, 60:90] = 1.0  # hand
    r = segment.run(_frame(depth), (50, 30, 100, 80))
    assert r.found and np.allclose(r.points[:, 2], 1.0) and len(r.points) == 900
    assert r.box_3d.shape == (2, 3) and r.n_segments == 2


@pytest.fixture(scope="module")
def rendered():
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    out = {}
    for name in ("close", "mid"):
        with Simulation(load_scene(f"scenes/{name}.yaml")) as s:
            out[name] = s.render()
    return out


@pytest.mark.parametrize("name", ["close", "mid"])
def test_rendered_hand_segment_lies_on_the_hand(rendered, name):
    f = rendered[name]
    r = segment.run(f.frame, f.truth.hand_box)
    assert r.found
    lab = f.mask[r.pixels[:, 1], r.pixels[:, 0]]
    on_hand = (lab == 5).mean()
    # The rest is the wrist/forearm the hand box also covers (human, id 4) and a few flying pixels; in the
    # close scene the Anny hand points across the shirt a few cm before it, and the shirt pixels at the
    # hand's depth inside the box come with it (0.77 of the segment on the hand, 0.91 in the mid scene).
    assert on_hand > {"close": 0.75, "mid": 0.85}[name], on_hand
    assert np.isin(lab, (4, 5)).mean() > 0.92
    visible = (f.mask == 5) & (f.frame.depth > 0)
    assert (lab == 5).sum() > 0.9 * visible.sum()  # and it holds nearly all of the hand
    assert len(r.arm_points) > 0


def test_arm_fallback_takes_the_separate_forearm():
    """The forearm is its own segment (a 6 cm depth step at the wrist): the context ring's pixels near
    the hand in depth become the arm points; with the fallback off there are none."""
    depth = np.full((120, 160), 3.0, np.float32)  # wall
    depth[50:62, 60:80] = 1.0  # hand, inside the box
    depth[52:60, 80:100] = 1.06  # forearm, outside the box, a separate segment
    box = (60, 48, 79, 64)
    on = segment.run(_frame(depth), box)
    off = segment.run(_frame(depth), box, SegmentConfig(arm_fallback_depth=0.0))
    assert on.found and off.found
    assert len(off.arm_points) == 0
    assert len(on.arm_points) >= 30
    assert np.all(on.arm_points[:, 0] > on.points[:, 0].max())  # all on the forearm side
    assert np.allclose(on.arm_points[:, 2], 1.06, atol=1e-5)


def test_ours_score_prefers_the_near_object_and_validates():
    depth = np.full((120, 160), 2.5, np.float32)
    depth[40:70, 60:90] = 1.0
    r = segment.run(_frame(depth), (50, 30, 100, 80), SegmentConfig(score="ours"))
    assert r.found and np.allclose(r.points[:, 2], 1.0)
    with pytest.raises(ValueError):
        SegmentConfig(score="biggest")


# --------------------------------------------------------------------------- reference implementation


def _reference_segment(depth, rgb, kk: Intrinsics, cfg: SegmentConfig = SegmentConfig()) -> np.ndarray:
    """Slow, obviously-correct Eq. 2.2/2.3 DBSCAN over every pixel pair of the window (grid angles):
    neighbours, core = more than M1 neighbours, BFS over core-core edges in raster order of the seed,
    border points take the first core neighbour in segment_grid's offset order, labels by size."""
    h, w = depth.shape
    z = depth.astype(np.float32)
    valid = np.isfinite(z) & (z > 0)
    z = np.where(valid, z, np.float32(0))
    xn = ((np.arange(w, dtype=np.float32) - np.float32(kk.cx)) / np.float32(kk.fx))[None, :]
    yn = ((np.arange(h, dtype=np.float32) - np.float32(kk.cy)) / np.float32(kk.fy))[:, None]
    rho = z * np.sqrt(np.float32(1) + xn * xn + yn * yn)
    valid &= (rho >= cfg.min_range) & (rho <= cfg.max_range)
    rn = (rho / np.float32(cfg.tau_rho)).astype(np.float32)
    hsv = segment._hsv01(np.ascontiguousarray(rgb))
    offs = segment._offsets(cfg, 1.0, 1.0)

    def neighbour(a, b, du, dv):
        c = (du / cfg.tau_phi_px) ** 2 + (dv / cfg.tau_psi_px) ** 2
        dr = np.float32(abs(rn[a] - rn[b]))
        t2 = np.float32(np.sqrt(max(cfg.tau_p2 - c, 0.0)))
        if c <= cfg.tau_p1 and dr <= np.float32(np.sqrt(cfg.tau_p1 - c)):
            return True
        if dr <= t2:
            diff = np.abs(hsv[a] - hsv[b])
            diff[0] = min(diff[0], np.float32(1) - diff[0])
            return bool((diff[0] * diff[0] + diff[1] * diff[1]) + diff[2] * diff[2] <= np.float32(cfg.tau_hsv**2))
        return False

    nbrs = {p: [] for p in zip(*np.nonzero(valid))}  # p -> [(offset rank, direction, q)]
    for v, u in nbrs:
        for rank, (du, dv) in enumerate(offs):
            q = (v + dv, u + du)
            if q in nbrs and neighbour((v, u), q, du, dv):
                nbrs[(v, u)].append((rank, 0, q))
                nbrs[q].append((rank, 1, (v, u)))
    core = {p for p, nb in nbrs.items() if len(nb) > cfg.m1}
    lab = np.full((h, w), -1, np.int64)
    k = 0
    for p in sorted(core):
        if lab[p] >= 0:
            continue
        lab[p] = k
        stack = [p]
        while stack:
            for _, _, q in nbrs[stack.pop()]:
                if q in core and lab[q] < 0:
                    lab[q] = k
                    stack.append(q)
        k += 1
    for p in nbrs:
        if p not in core:
            cands = sorted((r, d, q) for r, d, q in nbrs[p] if q in core)
            if cands:
                lab[p] = lab[cands[0][2]]
    sizes = np.bincount(lab[lab >= 0], minlength=k)
    remap = np.empty(k, np.int64)
    remap[np.argsort(-sizes, kind="stable")] = np.arange(k)
    return np.where(lab >= 0, remap[np.maximum(lab, 0)], -1)


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal up to a permutation of the labels (and -1 in the same places)."""
    if not np.array_equal(a < 0, b < 0):
        return False
    m = a >= 0
    pairs = np.unique(np.stack([a[m], b[m]]), axis=1)
    return len(np.unique(pairs[0])) == len(np.unique(pairs[1])) == pairs.shape[1]


def _busy_crop(rng, h=36, w=44):
    """Three surfaces with depth steps around tau_p1/tau_p2, noise, holes, colour patches, speckle."""
    v, u = np.mgrid[0:h, 0:w]
    depth = (1.0 + 0.002 * u + rng.normal(0, 0.004, (h, w))).astype(np.float32)
    depth[:, w // 2 :] += 0.043  # joins only where the colours agree
    depth[h // 2 :, : w // 3] = 1.6 + rng.normal(0, 0.01, (h - h // 2, w // 3))
    depth[rng.random((h, w)) < 0.08] = 0.0
    depth[2:6, 2:6] = np.nan
    rgb = np.full((h, w, 3), (200, 40, 40), np.uint8)
    rgb[(u // 5 + v // 7) % 3 == 0] = (20, 20, 20)
    rgb[rng.random((h, w)) < 0.1] = (40, 200, 60)
    return depth, rgb


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_grid_matches_the_reference_on_a_busy_crop(seed):
    rng = np.random.default_rng(seed)
    depth, rgb = _busy_crop(rng)
    h, w = depth.shape
    kk = Intrinsics(fx=589.3, fy=589.3, cx=w / 2 - 0.5, cy=h / 2 - 0.5, width=w, height=h)
    for cfg in (SegmentConfig(), SegmentConfig(m1=6, tau_hsv=0.3)):
        ref = _reference_segment(depth, rgb, kk, cfg)
        got = segment_grid(depth, rgb, kk, cfg)
        assert ref.max() >= 1  # several segments, noise and border points: a real test
        assert _same_partition(ref, got)
        assert np.array_equal(ref, got)  # same numbering too: by size, ties by the first core pixel


def test_segment_grid_matches_the_reference_on_a_rendered_crop(rendered):
    f = rendered["close"].frame
    x0, y0, x1, y1 = (int(round(b)) for b in rendered["close"].truth.hand_box)
    cx, cy = (x0 + x1) // 2, (y0 + y1) // 2
    win = (slice(cy - 24, cy + 24), slice(cx - 30, cx + 30))
    depth, rgb = f.depth[win], np.ascontiguousarray(f.rgb[win])
    kk = Intrinsics(
        fx=f.intrinsics.fx, fy=f.intrinsics.fy, cx=f.intrinsics.cx - (cx - 30), cy=f.intrinsics.cy - (cy - 24), width=60, height=48
    )
    ref = _reference_segment(depth, rgb, kk)
    got = segment_grid(depth, rgb, kk)
    assert (ref >= 0).sum() > 500
    assert np.array_equal(ref, got)


def test_ours_prefers_the_hand_over_an_arm_passing_in_front():
    # A hand (1.5 m) filling its box, and a nearer bar (1.2 m, the other arm) crossing the box and
    # running far beyond it: the thesis's nearness picks the bar, ours the hand.
    depth = np.full((120, 160), 3.0, np.float32)
    depth[40:80, 60:100] = 1.5
    depth[50:64, 0:160] = 1.2
    box = (60, 40, 99, 79)
    thesis = segment.run(_frame(depth), box)
    ours = segment.run(_frame(depth), box, segment.OURS)
    assert np.allclose(thesis.points[:, 2], 1.2, atol=1e-5)
    assert np.allclose(ours.points[:, 2], 1.5, atol=1e-5)


def test_ours_joins_a_finger_split_off_by_a_depth_step():
    # Fist at 1.0 m; a finger below it 5.5 cm further away (a depth step beyond tau_rho): two segments.
    depth = np.full((120, 160), 3.0, np.float32)
    depth[40:70, 60:90] = 1.0
    depth[70:90, 72:78] = 1.055
    box = (60, 40, 89, 89)
    thesis = segment.run(_frame(depth), box)
    ours = segment.run(_frame(depth), box, segment.OURS)
    assert thesis.found and ours.found
    assert np.allclose(thesis.points[:, 2], 1.0, atol=1e-5)
    assert len(ours.points) == len(thesis.points) + 20 * 6
    far_off = depth.copy()
    far_off[70:90, 72:78] = 1.2  # 20 cm behind: not the same hand
    assert len(segment.run(_frame(far_off), box, segment.OURS).points) == len(thesis.points)


def test_ours_takes_the_forearm_from_a_neighbouring_segment():
    depth = np.full((120, 160), 3.0, np.float32)
    depth[50:62, 60:80] = 1.0  # hand, inside the box
    depth[52:60, 80:100] = 1.07  # forearm: 7 cm step at the wrist, beyond the depth fallback's reach
    box = (60, 48, 79, 64)
    off = segment.run(_frame(depth), box, SegmentConfig(arm_fallback_depth=0.05))
    on = segment.run(_frame(depth), box, SegmentConfig(arm_fallback_depth=0.05, arm_join_gap=0.1))
    assert len(off.arm_points) == 0
    assert len(on.arm_points) >= 30 and np.allclose(on.arm_points[:, 2], 1.07, atol=1e-5)


def test_ours_drops_an_arm_passing_through_the_box_for_the_hand_behind_it():
    # The other arm (1.2 m, 24 px wide) runs through the box top to bottom and beyond, in front of a
    # small hand (1.5 m) seen on both sides of it: the size + nearness score picks the arm (inside
    # share 0.5, continuing out on both sides: mean unit vector to its ring pixels ~0); through_resultant
    # then takes the best segment lying wholly inside the box, the hand's larger visible part.
    depth = np.full((120, 160), 3.0, np.float32)
    depth[50:66, 60:100] = 1.5
    depth[:, 70:94] = 1.2
    box = (60, 40, 99, 79)
    plain = segment.run(_frame(depth), box, SegmentConfig(score="ours", join_gap=0.06, arm_join_gap=0.1))
    ours = segment.run(_frame(depth), box, segment.OURS)
    assert segment.OURS.through_resultant > 0 and SegmentConfig().through_resultant == 0  # the thesis: off
    assert np.allclose(plain.points[:, 2], 1.2, atol=1e-5)
    assert np.allclose(ours.points[:, 2], 1.5, atol=1e-5)
    assert len(ours.points) == 10 * 16 and np.all(ours.pixels[:, 0] < 70)  # the left part (10 x 16 px)
    # an arm that ends in the box (a forearm entering from one side) is kept
    one_side = depth.copy()
    one_side[76:, 70:94] = 3.0
    kept = segment.run(_frame(one_side), box, segment.OURS)
    assert np.allclose(kept.points[:, 2], 1.2, atol=1e-5)
    assert np.all(kept.arm_points[:, 1] < 0)  # its arm leaves upwards
