"""Articulated hand (palm, thumb, four fingers) and the smooth-mesh helpers the human uses.

Hand frame (right hand, ``side = +1``): origin at the wrist joint, +x along the
fingers, -z out of the palm (palm down when the frame is the identity), thumb
towards +y. The left hand is the mirror image (y -> -y), so every y offset and
every rotation about x or z takes the sign ``s``. Each phalanx is a tapered
capsule in its proximal joint's frame (x along the bone); the palm is the convex
hull of spheres, so the depth image of the hand is rounded like a real one.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh
from scipy.optimize import least_squares

from sim.transforms import rot_x, rot_y, rot_z, tf

FINGERS: tuple[str, ...] = ("index", "middle", "ring", "little")

# Adult hand at scale 1 (metres): MCP joint (x, y), phalanx lengths, proximal radius.
_MCP = {"index": (0.092, 0.030), "middle": (0.095, 0.010), "ring": (0.090, -0.010), "little": (0.081, -0.030)}
_LEN = {"index": (0.037, 0.022, 0.0175), "middle": (0.042, 0.026, 0.019), "ring": (0.039, 0.025, 0.018), "little": (0.031, 0.019, 0.016)}
_RAD = {"index": 0.0090, "middle": 0.0092, "ring": 0.0085, "little": 0.0076}
_THUMB_CMC = (0.022, 0.020, -0.008)
_THUMB_LEN = (0.040, 0.032, 0.027)
_THUMB_RAD = (0.0125, 0.0105, 0.0095)
_THUMB_BASE_DEG, _THUMB_TWIST_DEG = 35.0, 50.0
_TAPER = (1.0, 0.92, 0.85)


def loft(z, a, b, cx=None, cy=None, n: int = 16) -> trimesh.Trimesh:
    """Closed surface through elliptical rings along local z (semi-axes a in x, b in y).

    The first and last rings must have zero size; they become single pole vertices.
    """
    verts, faces = _loft_arrays(z, a, b, cx, cy, n)
    return trimesh.Trimesh(verts, faces, process=False)


@functools.lru_cache(maxsize=32)
def _loft_faces(rings: int, n: int) -> np.ndarray:
    """Faces of a loft with ``rings`` inner rings of ``n`` vertices between two poles (shared, read-only)."""
    m = rings
    k = np.arange(n)
    k1 = (k + 1) % n
    faces = [np.stack([np.zeros(n, int), 1 + k1, 1 + k], 1)]
    for i in range(m - 1):
        lo, hi = 1 + i * n, 1 + (i + 1) * n
        faces += [np.stack([lo + k, lo + k1, hi + k1], 1), np.stack([lo + k, hi + k1, hi + k], 1)]
    top, last = 1 + m * n, 1 + (m - 1) * n
    faces.append(np.stack([np.full(n, top), last + k, last + k1], 1))
    out = np.vstack(faces)
    out.setflags(write=False)
    return out


def _loft_arrays(z, a, b, cx=None, cy=None, n: int = 16) -> tuple[np.ndarray, np.ndarray]:
    z, a, b = (np.asarray(v, dtype=np.float64) for v in (z, a, b))
    cx = np.zeros_like(z) if cx is None else np.asarray(cx, dtype=np.float64)
    cy = np.zeros_like(z) if cy is None else np.asarray(cy, dtype=np.float64)
    th = 2 * np.pi * np.arange(n) / n
    inner = slice(1, len(z) - 1)
    rings = np.stack(
        [
            cx[inner, None] + a[inner, None] * np.cos(th),
            cy[inner, None] + b[inner, None] * np.sin(th),
            np.broadcast_to(z[inner, None], (len(z) - 2, n)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    verts = np.vstack([[cx[0], cy[0], z[0]], rings, [cx[-1], cy[-1], z[-1]]])
    return verts, _loft_faces(len(z) - 2, n)


Z_TO_X = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # rot_y(90 deg): local z -> x


def along_x(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A loft built along z, turned so that its axis is +x (its semi-axis a then lies along -z)."""
    return trimesh.Trimesh(mesh.vertices @ Z_TO_X.T, mesh.faces, process=False)


def loft_along_x(z, a, b, cx=None, cy=None, n: int = 16) -> trimesh.Trimesh:
    """``along_x(loft(z, a, b, cx, cy, n))`` without the intermediate mesh."""
    verts, faces = _loft_arrays(z, a, b, cx, cy, n)
    return trimesh.Trimesh(verts @ Z_TO_X.T, faces, process=False)


def capsule(length: float, r0: float, r1: float | None = None, n: int = 12, cap_rings: int = 3) -> trimesh.Trimesh:
    """Tapered capsule along +x: segment 0..length, hemispherical caps of radius r0 and r1 beyond it."""
    r1 = r0 if r1 is None else r1
    al = np.linspace(0.0, np.pi / 2, cap_rings + 1)
    z = np.concatenate([-r0 * np.cos(al), length + r1 * np.sin(al)])
    r = np.concatenate([r0 * np.sin(al), r1 * np.cos(al)])
    verts, faces = _loft_arrays(z, r, r, n=n)
    return trimesh.Trimesh(verts @ Z_TO_X.T, faces, process=False)


def ellipsoid(a: float, b: float, c: float, n: int = 16, rings: int = 10) -> trimesh.Trimesh:
    """Ellipsoid with semi-axes a (x), b (y), c (z), centred at the origin."""
    t = np.linspace(0.0, np.pi, rings + 1)
    return loft(-c * np.cos(t), a * np.sin(t), b * np.sin(t), n=n)


@functools.lru_cache(maxsize=4)
def _unit_icosphere(subdivisions: int) -> np.ndarray:
    v = np.array(trimesh.creation.icosphere(subdivisions=subdivisions).vertices)
    v.setflags(write=False)
    return v


def _sphere_points(centers, radii, subdivisions: int = 2) -> np.ndarray:
    unit = _unit_icosphere(subdivisions)
    return np.vstack([np.asarray(c) + r * unit for c, r in zip(centers, radii)])


def sphere_hull(centers, radii, subdivisions: int = 2) -> trimesh.Trimesh:
    """Convex hull of spheres: a rounded blob such as the palm."""
    return trimesh.convex.convex_hull(_sphere_points(centers, radii, subdivisions))


@functools.lru_cache(maxsize=2)
def _palm_hull_template(s: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(indices into the sphere points, faces) of the palm hull of side ``s`` at scale 1; (None, None)
    when the hull's vertices are not exactly some of the points (then every palm is hulled afresh)."""
    c, r = [], []
    for f in FINGERS:
        x, y = _MCP[f]
        c.append((x - 0.008, y * 1.06, 0.0))
        r.append(_RAD[f] + 0.0015)
    c += _PALM_EXTRA_CENTERS
    r += _PALM_EXTRA_RADII
    c = np.array(c) * 1.0
    c[:, 1] *= s
    pts = _sphere_points(c, np.array(r) * 1.0)
    hull = trimesh.convex.convex_hull(pts)
    where = {tuple(p): i for i, p in enumerate(pts)}
    try:
        idx = np.array([where[tuple(v)] for v in np.asarray(hull.vertices)])
    except KeyError:
        return None, None
    faces = np.array(hull.faces)
    idx.setflags(write=False)
    faces.setflags(write=False)
    return idx, faces


_PALM_EXTRA_CENTERS = [
    (0.008, 0.019, -0.001),
    (0.008, -0.019, -0.001),
    (0.032, 0.027, -0.005),
    (0.036, -0.025, -0.003),
    (0.058, 0.026, -0.002),
    (0.060, -0.026, -0.002),
    (0.050, 0.0, -0.004),
]
_PALM_EXTRA_RADII = [0.0125, 0.0125, 0.0140, 0.0125, 0.0120, 0.0115, 0.0125]


class HandShape:
    """Joint angles (degrees) of one hand shape.

    ``fingers`` is (4, 4): per finger (index..little) MCP flexion, MCP spread
    (+ = towards the thumb), PIP, DIP. ``thumb`` is (4,): CMC abduction (in the
    palm plane, away from the fingers), CMC flexion (across the palm), MCP, IP.
    """

    def __init__(self, fingers, thumb) -> None:
        self.fingers = np.asarray(fingers, dtype=np.float64).reshape(4, 4)
        self.thumb = np.asarray(thumb, dtype=np.float64).reshape(4)

    def jittered(self, rng: np.random.Generator | None, deg: float = 3.0) -> HandShape:
        """A copy with small natural curl variations (the index of a pointing hand stays nearly straight)."""
        if rng is None:
            return self
        f = self.fingers + rng.normal(0.0, deg, (4, 4)) * np.array([[0.3], [1], [1], [1]]) * [1, 0.3, 1, 1]
        return HandShape(f, self.thumb + rng.normal(0.0, deg * 0.5, 4))


_SPREAD = np.array([4.0, 0.0, -4.0, -9.0])
_EXT = np.stack([np.zeros(4), _SPREAD, np.zeros(4), np.zeros(4)], 1)
_CURL = np.tile([82.0, 0.0, 98.0, 55.0], (4, 1)) + np.array([[0, 2, 0, 0], [0, 0, 0, 0], [0, -2, 0, 0], [0, -4, 0, 0]])
_RELAX = np.array([[14.0, 4, 20, 10], [20, 0, 28, 12], [26, -4, 32, 14], [32, -8, 36, 16]])


@functools.lru_cache(maxsize=4)
def _segment_meshes(k: float) -> tuple[tuple[str, trimesh.Trimesh], ...]:
    """The finger and thumb segment capsules of a hand at scale ``k`` (as ``Hand`` sizes them): they do
    not depend on the side, so a person's two hands share them (read-only; 15 meshes, ~1 ms)."""
    out = []
    for f in FINGERS:
        L, r = tuple(v * k for v in _LEN[f]), tuple(_RAD[f] * k * t for t in _TAPER)
        out += [
            (f"{f}_1", capsule(L[0], r[0], r[1])),
            (f"{f}_2", capsule(L[1], r[1], r[2])),
            (f"{f}_3", capsule(L[2] - r[2], r[2], r[2] * 0.95)),
        ]
    L, r = tuple(v * k for v in _THUMB_LEN), tuple(v * k for v in _THUMB_RAD)
    out += [
        ("thumb_1", capsule(L[0], r[0], r[1])),
        ("thumb_2", capsule(L[1], r[1], r[2])),
        ("thumb_3", capsule(L[2] - r[2], r[2], r[2] * 0.95)),
    ]
    return tuple(out)


class Hand:
    """Geometry and forward kinematics of one articulated hand (20 DOF: 4 per finger, 4 thumb)."""

    JOINTS: tuple[str, ...] = tuple(
        [f"{f}_{j}" for f in FINGERS for j in ("mcp_flex", "mcp_spread", "pip", "dip")]
        + ["thumb_cmc_abd", "thumb_cmc_flex", "thumb_mcp", "thumb_ip"]
    )

    def __init__(self, side: int, scale: float = 1.0, _solve_shapes: bool = True) -> None:
        self.s = 1.0 if side >= 0 else -1.0
        self.scale = float(scale)
        k, s = self.scale, self.s
        self.mcp = {f: np.array([_MCP[f][0] * k, s * _MCP[f][1] * k, 0.0]) for f in FINGERS}
        self.lengths = {f: tuple(v * k for v in _LEN[f]) for f in FINGERS}
        self.radii = {f: tuple(_RAD[f] * k * t for t in _TAPER) for f in FINGERS}
        self.thumb_len = tuple(v * k for v in _THUMB_LEN)
        self.thumb_rad = tuple(v * k for v in _THUMB_RAD)
        self.cmc = np.array([_THUMB_CMC[0], s * _THUMB_CMC[1], _THUMB_CMC[2]]) * k
        self.palm_center = np.array([0.050 * k, 0.0, 0.0])
        self.meshes: dict[str, trimesh.Trimesh] = {"palm": self._palm_mesh()}
        self.meshes.update(_segment_meshes(self.scale))
        # Joint angles of the gestures do not depend on the scale (every length scales alike),
        # so the thumb contacts are solved once per side and shared.
        self.shapes = dict(_shapes_for_side(self.s)) if _solve_shapes else {}

    def _palm_mesh(self) -> trimesh.Trimesh:
        k, s = self.scale, self.s
        c, r = [], []
        for f in FINGERS:  # knuckle row
            x, y = _MCP[f]
            c.append((x - 0.008, y * 1.06, 0.0))
            r.append(_RAD[f] + 0.0015)
        c += _PALM_EXTRA_CENTERS
        r += _PALM_EXTRA_RADII
        c = np.array(c) * k
        c[:, 1] *= s
        r = np.array(r) * k
        # The hull's faces do not depend on the scale: take them from the hull at scale 1 (cached per
        # side) and only compute this scale's points (the same arithmetic as sphere_hull).
        idx, faces = _palm_hull_template(s)
        if idx is None:
            return sphere_hull(c, r)
        return trimesh.Trimesh(_sphere_points(c, r)[idx], faces, process=False)

    def fk(self, shape: HandShape) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Part poses (4x4, hand frame) and points (tips, joints) of the hand in ``shape``."""
        s, d = self.s, np.radians
        poses = {"palm": np.eye(4)}
        pts: dict[str, np.ndarray] = {}
        for i, f in enumerate(FINGERS):
            mcp, spread, pip, dip = d(shape.fingers[i])
            L = self.lengths[f]
            T1 = tf(rot_z(s * spread) @ rot_y(mcp), self.mcp[f])
            T2 = T1 @ tf(rot_y(pip), (L[0], 0, 0))
            T3 = T2 @ tf(rot_y(dip), (L[1], 0, 0))
            poses[f"{f}_1"], poses[f"{f}_2"], poses[f"{f}_3"] = T1, T2, T3
            pts[f"{f}_base"] = T1[:3, 3].copy()
            pts[f"{f}_tip"] = T3[:3, :3] @ [L[2], 0, 0] + T3[:3, 3]
            pts[f"{f}_dir"] = T3[:3, 0].copy()
        abd, flex, mcp, ip = d(shape.thumb)
        L = self.thumb_len
        R0 = rot_z(s * (math.radians(_THUMB_BASE_DEG) + abd)) @ rot_x(-s * math.radians(_THUMB_TWIST_DEG))
        T1 = tf(R0 @ rot_y(flex), self.cmc)
        T2 = T1 @ tf(rot_y(mcp), (L[0], 0, 0))
        T3 = T2 @ tf(rot_y(ip), (L[1], 0, 0))
        poses["thumb_1"], poses["thumb_2"], poses["thumb_3"] = T1, T2, T3
        pts["thumb_tip"] = T3[:3, :3] @ [L[2], 0, 0] + T3[:3, 3]
        pts["palm_center"] = self.palm_center.copy()
        return poses, pts

    def _thumb_to(self, fingers: np.ndarray, target_fn, x0) -> HandShape:
        """Solve the thumb angles so that its tip reaches ``target_fn(points, poses)``."""
        poses, pts = self.fk(HandShape(fingers, x0))
        target = target_fn(pts, poses)

        def res(x):
            return np.concatenate([(self.fk(HandShape(fingers, x))[1]["thumb_tip"] - target) / self.scale, 0.002 * np.radians(x - x0)])

        sol = least_squares(res, x0, bounds=([-25, -15, -15, -15], [70, 80, 80, 90]), xtol=1e-10)
        return HandShape(fingers, sol.x)

    def _gesture_shapes(self) -> dict[str, HandShape]:
        shapes: dict[str, HandShape] = {}
        point_f = _CURL.copy()
        point_f[0] = [0.0, 0.0, 0.0, 0.0]
        mid = 1

        def on_middle(pts, poses, fingers=(1,)):
            out = []
            for i in fingers:
                f = FINGERS[i]
                T = poses[f"{f}_2"]
                out.append(
                    T[:3, :3] @ [self.lengths[f][1] * 0.5, 0, 0] + T[:3, 3] + T[:3, 2] * (self.radii[f][1] + self.thumb_rad[2]) * 0.9
                )
            return np.mean(out, axis=0)

        shapes["point"] = self._thumb_to(point_f, lambda p, q: on_middle(p, q, (mid,)), np.array([5.0, 40, 30, 20]))
        shapes["point-thumb-out"] = HandShape(point_f, [30.0, -5, 0, 5])
        shapes["open-palm"] = HandShape(np.stack([np.zeros(4), _SPREAD * 1.6, np.zeros(4), np.zeros(4)], 1), [25.0, -5, 5, 5])
        shapes["wave"] = shapes["open-palm"]
        shapes["fist"] = self._thumb_to(_CURL, lambda p, q: on_middle(p, q, (0, 1)), np.array([5.0, 40, 30, 20]))
        shapes["thumbs-up"] = HandShape(_CURL, [52.0, -12, 0, 0])
        ok_f = _EXT.copy()
        ok_f[1:, 1] *= 1.5
        ok_f[0] = [38.0, 0.0, 52.0, 30.0]
        shapes["ok"] = self._thumb_to(
            ok_f, lambda p, q: p["index_tip"] - 0.004 * self.scale * q["index_3"][:3, 0], np.array([5.0, 40, 20, 20])
        )
        shapes["relaxed"] = HandShape(_RELAX, [8.0, 15, 10, 12])
        return shapes


@functools.lru_cache(maxsize=2)
def _shapes_for_side(s: float) -> dict[str, HandShape]:
    return Hand(int(s), 1.0, _solve_shapes=False)._gesture_shapes()
