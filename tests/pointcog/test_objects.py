"""pointcog.objects: floor plane, candidate objects, exclusions, degenerate frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pointcog import objects
from pointcog.objects import FloorObjects, ObjectsConfig
from pointcog.types import INSTANCE_IDS, Intrinsics, RGBDFrame

# --------------------------------------------------------------------------- synthetic ray caster


def camera_pose(height: float = 0.5, pitch_deg: float = 0.0) -> np.ndarray:
    """T_world_camera of a camera at (0, 0, height) looking along world +x, pitched down."""
    p = math.radians(pitch_deg)
    z = np.array([math.cos(p), 0.0, -math.sin(p)])
    x = np.array([0.0, -1.0, 0.0])
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = [0.0, 0.0, height]
    return T


def raycast(
    T: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]], intr: Intrinsics, floor: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth (H,W), rgb and per-pixel hit id (0 floor, k+1 box k, -1 nothing) of a world with
    the floor z = 0 and axis-aligned boxes (min, max) in world coordinates."""
    h, w = intr.height, intr.width
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    dc = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)], axis=-1)
    dw = dc @ T[:3, :3].T
    o = T[:3, 3]
    t = np.full((h, w), np.inf)
    hit = np.full((h, w), -1)
    if floor:
        with np.errstate(divide="ignore", invalid="ignore"):
            tf = np.where(dw[..., 2] < 0, -o[2] / dw[..., 2], np.inf)
        t, hit = np.where(tf < t, tf, t), np.where(tf < t, 0, hit)
    for k, (lo, hi) in enumerate(boxes):
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - o) / dw
            t2 = (hi - o) / dw
        tn = np.nanmax(np.minimum(t1, t2), axis=-1)
        tx = np.nanmin(np.maximum(t1, t2), axis=-1)
        ok = (tx >= tn) & (tn > 0) & (tn < t)
        t, hit = np.where(ok, tn, t), np.where(ok, k + 1, hit)
    depth = np.where(np.isfinite(t) & (t < 4.5), t, 0.0).astype(np.float32)  # dc_z = 1: depth = t
    hit = np.where(depth > 0, hit, -1)
    colours = np.array([[120, 110, 100], [200, 30, 30], [30, 40, 200], [30, 200, 30]], dtype=np.uint8)
    rgb = colours[np.clip(hit, 0, 3)]
    rgb[hit < 0] = 0
    return depth, rgb, hit


INTR = Intrinsics.kinect_v1(640, 480)
# Two boxes taller than the camera (no top face in view), one each side of the optical axis
# (side faces edge-on): only their front faces show, so every visible point is well sampled.
BOXES = [
    (np.array([1.5, -0.6, 0.0]), np.array([1.8, 0.0, 0.6])),
    (np.array([2.6, 0.0, 0.0]), np.array([2.9, 0.5, 0.7])),
]


def synthetic(pitch_deg: float = 0.0, boxes=BOXES, floor: bool = True, with_pose: bool = True):
    T = camera_pose(0.5, pitch_deg)
    depth, rgb, hit = raycast(T, boxes, INTR, floor)
    frame = RGBDFrame(rgb=rgb, depth=depth, intrinsics=INTR, T_world_camera=T if with_pose else None)
    return frame, hit, T


def expected_plane(T: np.ndarray) -> np.ndarray:
    return np.append(T[2, :3], T[2, 3])


@pytest.mark.parametrize("method", ["ransac", "odometry"])
@pytest.mark.parametrize("pitch", [0.0, 12.0, -8.0])
def test_plane_and_two_boxes(method: str, pitch: float) -> None:
    frame, hit, T = synthetic(pitch)
    cfg = ObjectsConfig(floor_method=method)
    res = objects.run(frame, cfg)
    assert isinstance(res, FloorObjects) and res.found, res.reason
    assert res.floor_source == method
    plane = expected_plane(T)
    assert math.degrees(math.acos(min(1.0, float(res.floor_plane[:3] @ plane[:3])))) < 0.5
    assert abs(res.floor_plane[3] - 0.5) < 0.005
    assert len(res.candidates) == 2
    pts = INTR.backproject(frame.depth)
    height = pts @ plane[:3] + plane[3]
    for k in (1, 2):
        sel = (hit == k) & (height > cfg.floor_margin)
        want = pts[sel].mean(axis=0)
        best = min(res.candidates, key=lambda c: np.linalg.norm(c.centroid - want))
        assert np.linalg.norm(best.centroid - want) < 0.01
        assert abs(best.n_points - int(sel.sum())) <= 0.05 * sel.sum()
        assert np.all(hit[best.pixels[:, 1], best.pixels[:, 0]] == k)  # no floor in the object
        top = BOXES[k - 1][1][2]
        assert abs(best.height_max - top) < 0.02
        assert best.height_min < 0.05 or pitch < 0  # looking up, the box's foot is out of view
    assert res.ms > 0 and res.labels.shape == frame.depth.shape


def test_odometry_plane_checked_against_data() -> None:
    frame, _, T = synthetic(10.0)
    wrong = T.copy()
    wrong[2, 3] = 0.8  # odometry says the camera is 0.8 m up: the data disagrees
    bad = RGBDFrame(rgb=frame.rgb, depth=frame.depth, intrinsics=INTR, T_world_camera=wrong)
    res = objects.run(bad, ObjectsConfig(floor_method="odometry"))
    assert res.found and res.floor_source == "ransac"
    assert abs(res.floor_plane[3] - 0.5) < 0.005


def test_floor_out_of_view_uses_the_pose() -> None:
    # Camera tilted 30 deg up: no floor in view, a box 1 m tall right ahead.
    box = [(np.array([1.2, -0.2, 0.0]), np.array([1.5, 0.2, 1.0]))]
    frame, _, T = synthetic(-30.0, box)
    assert objects.run(RGBDFrame(rgb=frame.rgb, depth=frame.depth, intrinsics=INTR), ObjectsConfig()).found is False
    res = objects.run(frame, ObjectsConfig())
    assert res.found and res.floor_source == "odometry" and len(res.candidates) == 1


def test_walls_and_excluded_boxes_are_not_objects() -> None:
    wall = (np.array([3.0, -3.0, 0.0]), np.array([3.1, 3.0, 2.6]))
    tall_person = (np.array([2.0, -0.35, 0.0]), np.array([2.2, -0.05, 1.7]))
    boxes = [BOXES[0], wall, tall_person]
    frame, hit, _ = synthetic(0.0, boxes)
    res = objects.run(frame, ObjectsConfig())
    owners = {int(np.bincount(hit[c.pixels[:, 1], c.pixels[:, 0]] + 1).argmax()) - 1 for c in res.candidates}
    assert 2 not in owners  # the wall reaches the height limit / is wide
    assert owners == {1, 3}
    vs, us = np.nonzero(hit == 3)
    person_box = (float(us.min()), float(vs.min()), float(us.max()), float(vs.max()))
    res = objects.run(frame, ObjectsConfig(), exclude=(person_box,))
    owners = {int(np.bincount(hit[c.pixels[:, 1], c.pixels[:, 0]] + 1).argmax()) - 1 for c in res.candidates}
    assert owners == {1}
    assert any("person" in why for _, why in res.dropped)


def _frame(depth: np.ndarray, pose: bool = False) -> RGBDFrame:
    h, w = depth.shape
    return RGBDFrame(
        rgb=np.zeros((h, w, 3), np.uint8),
        depth=depth.astype(np.float32),
        intrinsics=Intrinsics.kinect_v1(w, h) if w >= 1 else None,
        T_world_camera=camera_pose() if pose else None,
    )


@pytest.mark.parametrize("kind", ["zero", "nan", "inf", "tiny", "wall", "floor-only", "near"])
@pytest.mark.parametrize("pose", [False, True])
def test_degenerate_frames_never_raise(kind: str, pose: bool) -> None:
    h, w = 120, 160
    if kind == "zero":
        depth = np.zeros((h, w))
    elif kind == "nan":
        depth = np.full((h, w), np.nan)
    elif kind == "inf":
        depth = np.full((h, w), np.inf)
        depth[::2] = -np.inf
    elif kind == "tiny":
        depth = np.ones((1, 1))
    elif kind == "wall":
        depth = np.full((h, w), 2.0)  # a fronto-parallel wall fills the view: no floor
    elif kind == "near":
        depth = np.full((h, w), 0.3)  # everything closer than min_range (the robot's own body)
    else:
        frame, _, _ = synthetic(5.0, [])
        depth = frame.depth
    frame = (
        _frame(depth, pose)
        if kind != "floor-only"
        else RGBDFrame(
            rgb=np.zeros(depth.shape + (3,), np.uint8), depth=depth, intrinsics=INTR, T_world_camera=camera_pose(0.5, 5.0) if pose else None
        )
    )
    for method in objects.FLOOR_METHODS:
        res = objects.run(frame, ObjectsConfig(floor_method=method), exclude=((0, 0, 5, 5), (np.nan, 0, 1, 1)))
        assert res.found is False and res.reason
        assert res.candidates == () and res.labels.shape == depth.shape
    if kind == "floor-only":
        assert res.floor_plane is not None


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        ObjectsConfig(floor_method="magic")
    with pytest.raises(ValueError):
        ObjectsConfig(downsample=0)


# --------------------------------------------------------------------------- rendered frames


def _owner(mask: np.ndarray, cand) -> tuple[int, float]:
    ids, counts = np.unique(mask[cand.pixels[:, 1], cand.pixels[:, 0]], return_counts=True)
    return int(ids[counts.argmax()]), float(counts.max() / counts.sum())


@pytest.fixture(scope="module", params=["demo.yaml", "cluttered.yaml"])
def rendered(request):
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation
    from tests.conftest import SCENES

    with Simulation(load_scene(SCENES / request.param)) as sim:
        yield sim.render()


@pytest.mark.parametrize("method", ["ransac", "odometry"])
def test_rendered_candidates(rendered, method: str) -> None:
    f = rendered
    t = f.truth
    res = objects.run(f.frame, ObjectsConfig(floor_method=method), (t.human_box, t.hand_box))
    assert res.found, res.reason
    true_plane = expected_plane(t.T_world_camera)
    assert math.degrees(math.acos(min(1.0, float(res.floor_plane[:3] @ true_plane[:3])))) < 1.0
    assert abs(res.floor_plane[3] - true_plane[3]) < 0.02
    owners = [_owner(f.mask, c) for c in res.candidates]
    not_objects = {INSTANCE_IDS[k] for k in ("floor", "wall", "robot", "human", "hand", "other_hand")}
    for (oid, _share), c in zip(owners, res.candidates):
        assert oid not in not_objects, f"candidate {c.label} ({c.n_points} px) is mostly instance {oid}"
    for o in t.objects:
        if int((f.mask == o.instance_id).sum()) > 500:
            assert any(oid == o.instance_id and share > 0.5 for oid, share in owners), f"{o.id} not a candidate"
