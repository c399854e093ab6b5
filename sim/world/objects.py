"""The floor object library: seeded, varied meshes of everyday objects.

The person in the scene points at these objects and the robot learns their
classes from 3D shape, so each class has a distinctive geometry (see
:mod:`sim.world.object_shapes`) with per-instance variation of proportions, size and
colour drawn from a caller-supplied generator. A :class:`FloorObject` holds the
render meshes (``VisualPart``) in the object frame -- origin on the floor under
the centre of the footprint, z up -- plus a convex hull for PyBullet.

Meshes from ``pybullet_data`` URDFs can be used too (``"pybullet:duck_vhacd.urdf"``).
"""

from __future__ import annotations

import functools
import os
import tempfile
from dataclasses import dataclass
from typing import cast

import numpy as np
import pybullet as p
import pybullet_data
import trimesh
from scipy.spatial import ConvexHull

from sim.world import distractors
from sim.world.object_shapes import BUILDERS, RADIUS_BOUND, Piece
from sim.world.parts import VisualPart
from sim.world.physics import World

CLASSES: tuple[str, ...] = tuple(BUILDERS)
#: Clutter that scenes may hold besides the floor objects (never a target, never learned): see sim.world.distractors.
DISTRACTORS: tuple[str, ...] = distractors.DISTRACTORS
_BUILDERS = {**BUILDERS, **distractors.BUILDERS}
_RADIUS_BOUND = {**RADIUS_BOUND, **distractors.RADIUS_BOUND}
PYBULLET_PREFIX = "pybullet:"

# pybullet_data models authored with y up: rotate them upright (x by +90 deg).
_Y_UP = {"duck_vhacd.urdf", "teddy_vhacd.urdf", "teddy_large.urdf"}


@dataclass(frozen=True, eq=False)
class FloorObject:
    """One object instance, in its own frame (z = 0 is its lowest point)."""

    class_name: str
    parts: tuple[VisualPart, ...]
    points: np.ndarray  # (N, 3) every vertex (z clamped to >= 0): the convex hull is taken from them
    footprint_radius: float  # contains every vertex's xy distance from the origin
    height: float
    bounds: np.ndarray  # (2, 3)
    triangles: int

    @functools.cached_property
    def collision_hull(self) -> tuple[np.ndarray, np.ndarray]:
        """(M, 3) convex-hull vertices and (F, 3) triangle indices into them, computed on first use
        (1-2 ms: the scene sampler, which only needs an object's size, never asks); qhull directly,
        without trimesh's mesh repair, is ~30x faster."""
        qh = ConvexHull(self.points)
        order = np.sort(qh.vertices)
        hull = np.ascontiguousarray(self.points[order], dtype=float)
        index = np.full(len(self.points), -1, dtype=np.int64)
        index[order] = np.arange(len(order))
        faces = index[qh.simplices]
        hull.setflags(write=False)
        faces.setflags(write=False)
        return hull, faces

    @property
    def collision_vertices(self) -> np.ndarray:
        """(M, 3) convex-hull vertices (see :attr:`collision_hull`)."""
        return self.collision_hull[0]


def _concatenate(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """``trimesh.util.concatenate`` for plain meshes (vertices and faces, vertex normals where every
    mesh holds some), without its visuals, attributes and metadata bookkeeping."""
    sizes = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    vertices = np.concatenate([np.asarray(m.vertices, dtype=np.float64) for m in meshes])
    faces = np.concatenate([np.asarray(m.faces) + o for m, o in zip(meshes, sizes)])
    normals = None
    if any("vertex_normals" in m._cache for m in meshes):
        normals = np.concatenate([m.vertex_normals for m in meshes])
    return trimesh.Trimesh(vertices=vertices, faces=faces, vertex_normals=normals, process=False)


def _finish(class_name: str, pieces: list[Piece], instance: str) -> FloorObject:
    """Merge same-material pieces, move to the object frame and compute the hull."""
    groups: dict[tuple, list[Piece]] = {}
    for pc in pieces:
        groups.setdefault((pc.color, pc.roughness, pc.metallic), []).append(pc)
    merged = [(g[0], "+".join(x.name for x in g), _concatenate([m for x in g for m in x.meshes])) for g in groups.values()]
    verts = np.vstack([m.vertices for _, _, m in merged])
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    shift = -np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
    parts = []
    for pc, name, mesh in merged:
        mesh.apply_translation(shift)
        parts.append(
            VisualPart(
                name=f"{instance}/{name}", mesh=mesh, color=pc.color, instance=instance, roughness=pc.roughness, metallic=pc.metallic
            )
        )
    verts = verts + shift
    verts[:, 2] = np.maximum(verts[:, 2], 0.0)  # exact zero floor despite rounding
    bounds = np.array([verts.min(axis=0), verts.max(axis=0)])
    bounds[0, 2] = 0.0
    for arr in (verts, bounds):
        arr.setflags(write=False)
    return FloorObject(
        class_name=class_name,
        parts=tuple(parts),
        points=verts,
        footprint_radius=float(np.sqrt((verts[:, :2] ** 2).sum(axis=1)).max()),
        height=float(bounds[1, 2]),
        bounds=bounds,
        triangles=int(sum(len(pt.mesh.faces) for pt in parts)),
    )


def build_object(
    class_name: str, rng: np.random.Generator, scale: float = 1.0, color: tuple[float, float, float] | None = None, instance: str = "object"
) -> FloorObject:
    """A new instance of ``class_name`` with shape, size and colour drawn from ``rng``.

    ``scale`` multiplies the sampled size; ``color`` (sRGB 0-1) replaces the main
    colour without changing the geometry. Same generator state, same meshes.
    """
    if class_name.startswith(PYBULLET_PREFIX):
        obj = build_pybullet_data_object(class_name[len(PYBULLET_PREFIX) :], scale, instance)
        if color is not None:
            obj = _recolor(obj, color)
        return obj
    if class_name not in _BUILDERS:
        raise ValueError(
            f"unknown object class {class_name!r}; classes: {', '.join(CLASSES)} "
            f"(or a distractor: {', '.join(DISTRACTORS)}; or {PYBULLET_PREFIX}<urdf in pybullet_data>)"
        )
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale!r}")
    pieces = _BUILDERS[class_name](rng, float(scale))
    if color is not None:
        c = tuple(float(v) for v in np.clip(color, 0.0, 1.0))
        for pc in pieces:
            if pc.main:
                pc.color = c  # type: ignore[assignment]
    return _finish(class_name, pieces, instance)


def scene_object(
    seed: int, object_id: str, class_name: str, scale: float = 1.0, color: tuple[float, float, float] | None = None
) -> FloorObject:
    """The object ``object_id`` of a scene with seed ``seed``: ``build_object`` with the scene's
    ``stream(seed, "object", object_id)``, as the simulator and the scene sampler both build it.

    The last results are kept (the sampler builds the target to check its visibility and the simulator
    then builds the same object; a multi-view dataset rebuilds nothing); callers must not modify them."""
    return _scene_object(
        int(seed),
        str(object_id),
        str(class_name),
        float(scale),
        None if color is None else (float(color[0]), float(color[1]), float(color[2])),
    )


@functools.lru_cache(maxsize=64)
def _scene_object(seed: int, object_id: str, class_name: str, scale: float, color: tuple[float, float, float] | None) -> FloorObject:
    from sim.rng import stream

    return build_object(class_name, stream(seed, "object", object_id), scale, color, instance=object_id)


def _recolor(obj: FloorObject, color: tuple[float, float, float]) -> FloorObject:
    r, g, b = (float(v) for v in np.clip(color, 0.0, 1.0))
    c = (r, g, b)
    parts = tuple(VisualPart(pt.name, pt.mesh, c, pt.instance, pt.roughness, pt.metallic) for pt in obj.parts)
    out = FloorObject(obj.class_name, parts, obj.points, obj.footprint_radius, obj.height, obj.bounds, obj.triangles)
    if "collision_hull" in obj.__dict__:
        out.__dict__["collision_hull"] = obj.collision_hull
    return out


#: The smallest side a floor object may have, m: a flat mesh (``pybullet:plane.urdf``) has no convex hull to
#: collide with and no inside to segment.
MIN_SIDE_M = 0.01


@functools.lru_cache(maxsize=64)
def _pybullet_extent(urdf: str, scale: float) -> tuple[float, tuple[float, float, float]]:
    """(footprint radius, (x, y, z) sides) of a pybullet_data URDF's mesh, built once per (urdf, scale)."""
    obj = build_pybullet_data_object(urdf, scale)
    sides = obj.bounds[1] - obj.bounds[0]
    return obj.footprint_radius, (float(sides[0]), float(sides[1]), float(sides[2]))


def pybullet_object_problem(urdf: str, scale: float = 1.0) -> str:
    """Why the pybullet_data URDF ``urdf`` cannot be a floor object (no file, no visual mesh, flat), or ''."""
    try:
        _, sides = _pybullet_extent(urdf, float(scale))
    except (ValueError, p.error) as exc:
        return str(exc)
    if min(sides) < MIN_SIDE_M:
        return f"{urdf!r} is flat ({sides[0]:.3f} x {sides[1]:.3f} x {sides[2]:.3f} m); a floor object needs every side >= {MIN_SIDE_M} m"
    return ""


def max_footprint_radius(class_name: str, scale: float = 1.0) -> float:
    """Upper bound of ``footprint_radius`` over every variation of a class."""
    if class_name.startswith(PYBULLET_PREFIX):
        return _pybullet_extent(class_name[len(PYBULLET_PREFIX) :], float(scale))[0]
    if class_name not in _RADIUS_BOUND:
        raise ValueError(f"unknown object class {class_name!r}; classes: {', '.join(CLASSES)} (or a distractor: {', '.join(DISTRACTORS)})")
    return _RADIUS_BOUND[class_name] * float(scale)


def object_pose(x: float, y: float, yaw: float) -> np.ndarray:
    """4x4 world pose of an object frame standing on the floor at (x, y) turned by yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = (x, y)
    return T


def hull_shape(client: int, vertices: np.ndarray, faces: np.ndarray) -> int:
    """A PyBullet convex collision shape of the hull (``vertices``, triangle ``faces``), read from a
    temporary OBJ file (PyBullet's OBJ reader needs the faces).

    ``createCollisionShape(GEOM_MESH, vertices=...)`` leaks (about 60 kB a shape of a few hundred
    points, never freed, not even by disconnecting: 115 MB over 2000 shapes); a shape loaded from
    a file does not. The file holds the hull's points at full float precision, so the shape is the
    same convex hull.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.asarray(faces) + 1
    rows = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()] + [f"f {a} {b} {c}" for a, b, c in faces.tolist()]
    fd, path = tempfile.mkstemp(prefix="pointcog-hull-", suffix=".obj")
    try:
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(rows) + "\n")
        return p.createCollisionShape(p.GEOM_MESH, fileName=path, physicsClientId=client)
    finally:
        os.unlink(path)


def add_to_world(world: World, name: str, obj: FloorObject, x: float, y: float, yaw: float, mass: float = 2.0) -> int:
    """Add ``obj`` as a convex PyBullet body resting on the floor; returns the body id.

    The inertial frame is the object frame, so ``world.pose(name)`` equals
    :func:`object_pose` until the body moves (and the object cannot topple).
    """
    cid = world.client
    shape = hull_shape(cid, *obj.collision_hull)
    quat = p.getQuaternionFromEuler([0.0, 0.0, float(yaw)], physicsClientId=cid)
    body = p.createMultiBody(
        baseMass=float(mass),
        baseCollisionShapeIndex=shape,
        basePosition=[float(x), float(y), 0.0],
        baseOrientation=quat,
        physicsClientId=cid,
    )
    # zero margin: the default 1 mm margin would lift the hull off the floor by 1 mm
    p.changeDynamics(body, -1, lateralFriction=0.8, rollingFriction=0.01, spinningFriction=0.01, collisionMargin=0.0, physicsClientId=cid)
    return world.add_body(name, body)


# ------------------------------------------------------------ pybullet_data


@functools.lru_cache(maxsize=16)
def _load_mesh(path: str) -> trimesh.Trimesh:
    return cast(trimesh.Trimesh, trimesh.load(path, force="mesh"))  # force="mesh": always a Trimesh


def _primitive(geom: int, dims: tuple[float, ...], mesh_file: str) -> trimesh.Trimesh | None:
    if geom == p.GEOM_MESH:
        m = _load_mesh(mesh_file).copy()
        m.apply_scale(np.asarray(dims[:3], dtype=float))
        return m
    if geom == p.GEOM_BOX:
        return trimesh.creation.box(extents=dims[:3])
    if geom == p.GEOM_SPHERE:
        return trimesh.creation.icosphere(2, radius=dims[0])
    if geom == p.GEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=dims[1], height=dims[0], sections=20)
    if geom == p.GEOM_CAPSULE:
        return trimesh.creation.capsule(height=dims[0], radius=dims[1], count=[12, 12])
    return None


def build_pybullet_data_object(urdf: str, scale: float = 1.0, instance: str = "object") -> FloorObject:
    """A FloorObject from the visual shapes of a ``pybullet_data`` URDF.

    The URDF is loaded in a temporary DIRECT client; every link's visual shapes
    (meshes or primitives) are placed with their link and visual frames, scaled,
    coloured from the URDF rgba, stood upright (known y-up models) and on z = 0.
    """
    path = os.path.join(pybullet_data.getDataPath(), urdf)
    if not urdf.endswith(".urdf") or not os.path.isfile(path):
        have = sorted(f for f in os.listdir(pybullet_data.getDataPath()) if f.endswith(".urdf"))
        raise ValueError(f"no URDF {urdf!r} in pybullet_data; available: {', '.join(have)}")
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(path, useFixedBase=True, physicsClientId=cid)
        shapes = p.getVisualShapeData(body, physicsClientId=cid)
        link_T = {-1: np.eye(4)}
        for li in sorted({s[1] for s in shapes} - {-1}):
            st = p.getLinkState(body, li, computeForwardKinematics=True, physicsClientId=cid)
            link_T[li] = _pose(st[4], st[5], cid)
        placed = [(s, link_T[s[1]] @ _pose(s[5], s[6], cid)) for s in shapes]
    finally:
        p.disconnect(cid)
    up = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]) if urdf in _Y_UP else np.eye(4)
    pieces = []
    for i, (s, T) in enumerate(placed):
        mesh_file = s[4].decode() if isinstance(s[4], bytes) else str(s[4])
        m = _primitive(s[2], tuple(s[3]), mesh_file)
        if m is None:
            continue
        m.apply_transform(up @ T)
        m.apply_scale(float(scale))
        rgba = s[7]
        pieces.append(Piece(f"visual{i}", [m], (float(rgba[0]), float(rgba[1]), float(rgba[2])), 0.7, main=True))
    if not pieces:
        raise ValueError(f"URDF {urdf!r} has no visual shapes that can be meshed")
    return _finish(PYBULLET_PREFIX + urdf, pieces, instance)


def _pose(pos: tuple[float, ...], quat: tuple[float, ...], cid: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(quat, physicsClientId=cid)).reshape(3, 3)
    T[:3, 3] = pos
    return T
