"""Floor object library: shapes, frames, sizes, determinism and physics rest."""

from __future__ import annotations

import numpy as np
import pytest

from sim.world.objects import (
    CLASSES,
    PYBULLET_PREFIX,
    FloorObject,
    add_to_world,
    build_object,
    build_pybullet_data_object,
    max_footprint_radius,
    object_pose,
)

SEEDS = range(20)
REQUIRED = ("chair", "office_chair", "trash_can", "pipe", "demijohn", "bucket", "box", "ball", "stool", "traffic_cone", "lamp", "bottle")


@pytest.fixture(scope="module")
def built() -> dict[str, list[FloorObject]]:
    return {c: [build_object(c, np.random.default_rng(s), instance=f"{c}{s}") for s in SEEDS] for c in CLASSES}


def _verts(o: FloorObject) -> np.ndarray:
    return np.vstack([pt.mesh.vertices for pt in o.parts])


def test_required_classes_present():
    assert set(REQUIRED) <= set(CLASSES) and len(CLASSES) >= 12


@pytest.mark.parametrize("cls", CLASSES)
def test_frame_bounds_and_footprint(built, cls):
    bound = max_footprint_radius(cls)
    for o in built[cls]:
        v = _verts(o)
        assert o.class_name == cls
        assert abs(v[:, 2].min()) < 1e-9 and abs(o.bounds[0, 2]) < 1e-9
        np.testing.assert_allclose(o.bounds, [v.min(0), v.max(0)], atol=1e-9)
        assert o.height == pytest.approx(v[:, 2].max())
        # centred on the footprint
        np.testing.assert_allclose(o.bounds[0, :2] + o.bounds[1, :2], 0.0, atol=1e-9)
        r = np.hypot(v[:, 0], v[:, 1]).max()
        assert r <= o.footprint_radius + 1e-12 <= bound + 1e-12
        assert o.footprint_radius > 0.3 * bound  # the bound is not wildly loose
        assert 0 < o.triangles <= 2500
        assert o.triangles == sum(len(pt.mesh.faces) for pt in o.parts)
        assert all(pt.instance == f"{cls}{o.parts[0].instance[len(cls) :]}" for pt in o.parts)
        assert o.collision_vertices.shape[1] == 3 and abs(o.collision_vertices[:, 2].min()) < 1e-9
        colors = [pt.color for pt in o.parts]
        assert len(set(colors)) == len(colors), "parts of one colour should be merged"
        for pt in o.parts:
            assert pt.mesh.is_winding_consistent and pt.mesh.volume > 0
            assert all(0.0 <= c <= 1.0 for c in pt.color)


@pytest.mark.parametrize("cls", CLASSES)
def test_meshes_watertight(built, cls):
    for pt in built[cls][0].parts:
        assert pt.mesh.is_watertight, pt.name


def _ext(o: FloorObject) -> np.ndarray:
    return o.bounds[1] - o.bounds[0]


def test_plausible_sizes(built):
    for o in built["ball"]:
        d = _ext(o)
        assert 0.19 <= d[2] <= 0.31 and np.allclose(d, d[2], atol=0.01)
    for o in built["chair"]:
        seat = next(pt for pt in o.parts if "seat" in pt.name).mesh.vertices
        # seat top: highest vertex within the seat footprint's front half
        seat_top = seat[seat[:, 0] > 0][:, 2].max()
        assert 0.40 <= seat_top <= 0.50
        assert 0.75 <= o.height <= 0.95 and 0.38 <= _ext(o)[:2].min() <= 0.52
    for o in built["office_chair"]:
        assert 0.85 <= o.height <= 1.25 and 0.5 <= _ext(o)[:2].max() <= 0.8
    for o in built["bottle"]:
        assert 0.25 <= o.height <= 0.35 and _ext(o)[:2].max() <= 0.1
    for o in built["lamp"]:
        assert 1.35 <= o.height <= 1.85
    for o in built["trash_can"]:
        assert 0.44 <= o.height <= 0.72
    for o in built["traffic_cone"]:
        assert 0.44 <= o.height <= 0.76
    for o in built["pipe"]:
        d = _ext(o)
        assert d[0] >= 0.6 and d[0] > 2 * d[2] and abs(d[1] - d[2]) < 1e-3  # lying along x
    for o in built["demijohn"]:
        assert 0.3 <= o.height <= 0.7 and 0.28 <= _ext(o)[:2].max() <= 0.46
    for o in built["bucket"]:
        assert 0.23 <= o.height <= 0.45


def test_open_vessels_are_hollow(built):
    """Trash cans and buckets are open shells: near the axis there is only the floor, no lid."""
    for cls in ("trash_can", "bucket"):
        for o in built[cls][:5]:
            v = o.parts[0].mesh.vertices
            r = np.hypot(v[:, 0], v[:, 1])
            assert v[r < 0.5 * r.max(), 2].max() < 0.02, cls
            assert v[:, 2].max() > 0.2


def test_scale_and_color_override():
    a = build_object("bucket", np.random.default_rng(3))
    b = build_object("bucket", np.random.default_rng(3), scale=2.0, color=(0.1, 0.2, 0.3))
    assert b.height == pytest.approx(2 * a.height) and b.footprint_radius == pytest.approx(2 * a.footprint_radius)
    assert (0.1, 0.2, 0.3) in [pt.color for pt in b.parts]
    assert max_footprint_radius("bucket", 2.0) == pytest.approx(2 * max_footprint_radius("bucket"))


@pytest.mark.parametrize("cls", CLASSES)
def test_deterministic(cls):
    a, b, c = (build_object(cls, np.random.default_rng(s)) for s in (7, 7, 8))
    assert [pt.mesh.vertices.tobytes() for pt in a.parts] == [pt.mesh.vertices.tobytes() for pt in b.parts]
    assert [pt.color for pt in a.parts] == [pt.color for pt in b.parts]
    assert [pt.mesh.vertices.tobytes() for pt in a.parts] != [pt.mesh.vertices.tobytes() for pt in c.parts]


def test_unknown_class():
    with pytest.raises(ValueError, match="sofa") as err:
        build_object("sofa", np.random.default_rng(0))
    assert "chair" in str(err.value)
    with pytest.raises(ValueError, match="sofa"):
        max_footprint_radius("sofa")


def test_object_pose():
    T = object_pose(1.0, -2.0, np.pi / 2)
    np.testing.assert_allclose(T @ [1.0, 0.0, 0.0, 1.0], [1.0, -1.0, 0.0, 1.0], atol=1e-12)


def test_objects_rest_on_floor(world):
    placed = {}
    for i, cls in enumerate(CLASSES):
        o = build_object(cls, np.random.default_rng(i), instance=cls)
        x, y, yaw = 2.5 * (i % 4), 2.5 * (i // 4), 0.4 * i
        body = add_to_world(world, cls, o, x, y, yaw)
        assert world.body(cls) == body
        placed[cls] = object_pose(x, y, yaw)
        np.testing.assert_allclose(world.pose(cls), placed[cls], atol=1e-9)
    world.step(240)
    for cls, T0 in placed.items():
        T = world.pose(cls)
        assert np.linalg.norm(T[:3, 3] - T0[:3, 3]) < 2e-3, cls
        assert T[2, 2] > np.cos(np.radians(1.0)), cls
    assert world.contacts("chair") == []


def test_pybullet_data_object(world):
    o = build_object(PYBULLET_PREFIX + "duck_vhacd.urdf", np.random.default_rng(0), instance="duck")
    v = _verts(o)
    assert abs(v[:, 2].min()) < 1e-9 and 0.03 < o.height < 0.15
    assert np.hypot(v[:, 0], v[:, 1]).max() <= o.footprint_radius + 1e-12
    assert o.parts[0].color == pytest.approx((1.0, 1.0, 0.4)) and o.parts[0].instance == "duck"
    assert max_footprint_radius(PYBULLET_PREFIX + "duck_vhacd.urdf") == pytest.approx(o.footprint_radius)
    ball = build_pybullet_data_object("soccerball.urdf", scale=0.22)
    assert _ext(ball) == pytest.approx([0.22, 0.22, 0.22], abs=0.005)
    add_to_world(world, "duck", o, 0.0, 0.0, 0.0, mass=0.1)
    world.step(240)
    assert np.linalg.norm(world.pose("duck")[:3, 3]) < 2e-3
    with pytest.raises(ValueError, match="nope.urdf"):
        build_pybullet_data_object("nope.urdf")
