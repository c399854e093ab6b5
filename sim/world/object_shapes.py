"""Mesh builders for the floor object classes (used by :mod:`sim.world.objects`).

Each builder takes a seeded ``numpy.random.Generator`` and a size factor and
returns a list of :class:`Piece` (a named, single-coloured group of meshes).
Shapes are made from trimesh primitives, revolved profiles and convex prisms so
that classes differ by 3D shape, not just by colour. All draws come from the
given generator in a fixed order (colour draws happen even when the caller
overrides the colour, so geometry never depends on the colour argument).

``RADIUS_BOUND`` holds, per class, an upper bound on the footprint radius at
size factor 1, derived from the upper ends of the sampling ranges below.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import trimesh

from sim.transforms import rot_x, rot_y, rot_z, tf

Color = tuple[float, float, float]


@dataclass
class Piece:
    """A group of meshes that share one colour and material."""

    name: str
    meshes: list[trimesh.Trimesh]
    color: Color
    roughness: float = 0.8
    metallic: float = 0.0
    main: bool = field(default=False)  # takes the caller's colour override


# ----------------------------------------------------------------- helpers


def _box(extents: tuple[float, float, float], center: tuple[float, float, float], R: np.ndarray | None = None) -> trimesh.Trimesh:
    return fast_box(extents, tf(R, center))


_BOX_VERTICES = np.array(trimesh.creation.box().vertices) + 0.5  # the unit cube, corner at the origin
_BOX_FACES = np.array(trimesh.creation.box().faces)
_BOX_FACES_FLIPPED = np.ascontiguousarray(np.fliplr(_BOX_FACES))
for _a in (_BOX_VERTICES, _BOX_FACES, _BOX_FACES_FLIPPED):
    _a.setflags(write=False)


def fast_box(extents, transform: np.ndarray | None = None) -> trimesh.Trimesh:
    """``trimesh.creation.box(extents=extents, transform=transform)``: the same vertices and faces
    (same arithmetic), without its face-normal, metadata and cache bookkeeping (5-10x faster)."""
    from trimesh import transformations as tr

    vertices = _BOX_VERTICES - 0.5
    vertices *= np.asanyarray(extents, dtype=np.float64)
    faces = _BOX_FACES
    if transform is not None:
        T = np.asanyarray(transform, dtype=np.float64)
        if not trimesh.util.allclose(T, np.eye(4), 1e-8):
            vertices = tr.transform_points(vertices, matrix=T)
            rotated = not trimesh.util.allclose(T[:3, :3], np.eye(3), atol=1e-6)
            if rotated and tr.flips_winding(T):
                faces = _BOX_FACES_FLIPPED
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def fast_revolve(linestring, sections: int, transform: np.ndarray | None = None, metadata: dict | None = None) -> trimesh.Trimesh:
    """``trimesh.creation.revolve(linestring, sections=sections, transform=transform, metadata=metadata)``
    (a full revolution, processed): the same vertices, faces and metadata, by the same arithmetic. trimesh's
    vertex merge of the processed mesh (``grouping.merge_vertices``) is done here on the plain arrays,
    with the same rounding and ``unique_rows``, instead of through the mesh's cache bookkeeping (~3x faster).
    Falls back to trimesh where its strict checks are on or the arrays are not all finite."""
    from trimesh import grouping, triangles, util
    from trimesh import transformations as tr
    from trimesh.constants import tol

    if tol.strict:
        return trimesh.creation.revolve(linestring, sections=sections, transform=transform, metadata=metadata)
    linestring = np.asanyarray(linestring, dtype=np.float64)
    if len(linestring.shape) != 2 or linestring.shape[1] != 2:
        raise ValueError("linestring must be 2D!")
    # --- trimesh.creation.revolve, angle None (closed), cap False
    angle = np.pi * 2.0
    sections += 1
    theta = np.linspace(0, angle, sections)
    points = np.column_stack((np.cos(theta), np.sin(theta)))
    per = len(linestring)
    radius = linestring[:, 0]
    height = linestring[:, 1]
    vertices = np.column_stack(
        (np.tile(points, (1, per)).reshape((-1, 2)) * np.tile(radius, len(points)).reshape((-1, 1)), np.tile(height, len(points)))
    )
    vertices = vertices[:-per]
    slices = len(theta) - 1
    quad = np.array([0, per, 1, 1, per, per + 1])
    single = np.tile(quad, per - 1).reshape((-1, 3))
    single += np.tile(np.arange(per - 1), (2, 1)).T.reshape((-1, 1))
    single = single[triangles.area(vertices[single]) > tol.merge]
    offset = np.tile(np.arange(slices) * per, (len(single), 1)).T.reshape((-1, 1))
    stacked = np.tile(single.ravel(), slices).reshape((-1, 3))
    faces = (stacked + offset) % len(vertices)
    if transform is not None:
        vertices = tr.transform_points(vertices, transform)
        if tr.flips_winding(transform):
            faces = np.ascontiguousarray(np.fliplr(faces))
    faces = np.asarray(faces, dtype=np.int64)
    if len(vertices) == 0 or len(faces) == 0 or not np.isfinite(vertices).all():
        return trimesh.Trimesh(vertices=vertices, faces=faces, metadata=metadata)
    # --- Trimesh(...).process(): no infinite values to remove; merge_vertices (no texture, no normals)
    referenced = np.zeros(len(vertices), dtype=bool)
    referenced[faces] = True
    rounded = (vertices * (10 ** util.decimal_to_digits(tol.merge))).round().astype(np.int64)
    u, i = grouping.unique_rows(rounded[referenced], keep_order=True)
    inverse = np.zeros(len(vertices), dtype=np.int64)
    inverse[referenced] = i
    mask = np.nonzero(referenced)[0][u]
    if len(mask):  # update_vertices
        faces = inverse[faces.reshape(-1)].reshape((-1, 3))
        vertices = vertices[mask]
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, metadata=metadata)
    mesh.metadata["processed"] = True
    return mesh


def fast_cylinder(
    radius: float,
    height: float | None = None,
    sections: int | None = None,
    segment: np.ndarray | None = None,
    transform: np.ndarray | None = None,
) -> trimesh.Trimesh:
    """``trimesh.creation.cylinder(radius, height, sections, segment, transform)`` through :func:`fast_revolve`."""
    if segment is not None:
        transform, height = trimesh.creation._segment_to_cylinder(segment=segment)
    if height is None:
        raise ValueError("either `height` or `segment` must be passed!")
    half = abs(float(height)) / 2.0
    linestring = [[0, -half], [radius, -half], [radius, half], [0, half]]
    metadata = {"shape": "cylinder", "height": height, "radius": radius}
    if sections is None:
        sections = 32  # trimesh's default for a full revolution
    return fast_revolve(linestring, sections=sections, transform=transform, metadata=metadata)


def _cyl(r: float, z0: float, z1: float, xy: tuple[float, float] = (0.0, 0.0), sections: int = 20) -> trimesh.Trimesh:
    """Vertical cylinder from z0 to z1."""
    return fast_cylinder(radius=r, height=z1 - z0, sections=sections, transform=tf(None, (xy[0], xy[1], 0.5 * (z0 + z1))))


def _rod(p0: np.ndarray, p1: np.ndarray, r: float, sections: int = 12) -> trimesh.Trimesh:
    """Cylinder between two points (legs, bars)."""
    return fast_cylinder(radius=r, segment=np.array([p0, p1], dtype=float), sections=sections)


def _revolve(profile: np.ndarray, sections: int = 24) -> trimesh.Trimesh:
    """Solid of revolution about z from an (r, z) closed profile; outward normals."""
    profile = np.asarray(profile, dtype=float)
    if profile[0, 0] > 0 and not np.allclose(profile[0], profile[-1]):
        profile = np.vstack([profile, profile[:1]])  # a ring section: close the loop
    m = fast_revolve(profile, sections=sections)
    if m.volume < 0:
        m.invert()
    return m


def _shell(outer: np.ndarray, thickness: float, sections: int = 24, lip: float = 0.0) -> trimesh.Trimesh:
    """Open-topped hollow vessel: ``outer`` is the (r, z) wall from the bottom rim
    to the top rim; the inner wall is offset by ``thickness`` so the inside is
    visible from above. ``lip`` adds an outward rolled rim."""
    outer = np.asarray(outer, dtype=float)
    top_r, top_z = outer[-1]
    inner = outer[::-1].copy()
    inner[:, 0] -= thickness
    inner[-1, 1] = max(inner[-1, 1], thickness)
    rim = [[top_r + lip, top_z - 2 * lip], [top_r + lip, top_z]] if lip > 0 else []
    prof = np.vstack([[[0.0, 0.0]], outer, *([np.array(rim)] if rim else []), inner, [[0.0, inner[-1, 1]]]])
    return _revolve(prof, sections)


def _prism(poly: np.ndarray, z0: float, z1: float, T: np.ndarray | None = None) -> trimesh.Trimesh:
    """Extrude a convex counter-clockwise 2D polygon between z0 and z1 (fan caps)."""
    n = len(poly)
    v = np.vstack([np.c_[poly, np.full(n, z0)], np.c_[poly, np.full(n, z1)]])
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.vstack([np.c_[i, j, j + n], np.c_[i, j + n, i + n]])
    k = np.arange(1, n - 1)
    bottom = np.c_[np.zeros(n - 2, int), k + 1, k]
    top = np.c_[np.full(n - 2, n), k + n, k + 1 + n]
    m = trimesh.Trimesh(v, np.vstack([sides, bottom, top]), process=False)
    if T is not None:
        m.apply_transform(T)
    return m


def _rounded_rect(w: float, d: float, r: float, seg: int = 4) -> np.ndarray:
    """Counter-clockwise rounded rectangle outline (w along x, d along y)."""
    r = min(r, 0.49 * min(w, d))
    a = np.linspace(0.0, np.pi / 2, seg + 1)
    corners = []
    for q, (cx, cy) in enumerate([(w / 2 - r, d / 2 - r), (-w / 2 + r, d / 2 - r), (-w / 2 + r, -d / 2 + r), (w / 2 - r, -d / 2 + r)]):
        t = a + q * np.pi / 2
        corners.append(np.c_[cx + r * np.cos(t), cy + r * np.sin(t)])
    return np.vstack(corners)


def _tube(path: np.ndarray, r: float, ref: np.ndarray, sections: int = 8) -> trimesh.Trimesh:
    """Capped tube of radius r along a polyline; ``ref`` is a vector never parallel to it."""
    path = np.asarray(path, dtype=float)
    m = len(path)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    nrm = np.cross(tang, ref)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    bin_ = np.cross(tang, nrm)
    a = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    ring = path[:, None, :] + r * (np.cos(a)[None, :, None] * nrm[:, None, :] + np.sin(a)[None, :, None] * bin_[:, None, :])
    v = np.vstack([ring.reshape(-1, 3), path[[0, -1]]])
    i = np.arange(m - 1)[:, None] * sections
    k = np.arange(sections)[None, :]
    a0, a1 = i + k, i + (k + 1) % sections
    quads = np.vstack(
        [np.c_[a0.ravel(), a1.ravel(), (a1 + sections).ravel()], np.c_[a0.ravel(), (a1 + sections).ravel(), (a0 + sections).ravel()]]
    )
    c0, c1 = m * sections, m * sections + 1
    kk = np.arange(sections)
    cap0 = np.c_[np.full(sections, c0), (kk + 1) % sections, kk]
    last = (m - 1) * sections
    cap1 = np.c_[np.full(sections, c1), last + kk, last + (kk + 1) % sections]
    mesh = trimesh.Trimesh(v, np.vstack([quads, cap0, cap1]), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _color(rng: np.random.Generator, palette: list[Color], jitter: float = 0.04) -> Color:
    """A palette entry with a small per-instance jitter."""
    base = np.asarray(palette[int(rng.integers(len(palette)))], dtype=float)
    c = np.clip(base + rng.normal(0.0, jitter, 3), 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]))


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


WOOD = [(0.55, 0.36, 0.2), (0.72, 0.53, 0.34), (0.36, 0.22, 0.12), (0.85, 0.72, 0.52)]
METAL = [(0.62, 0.63, 0.65), (0.15, 0.15, 0.16), (0.8, 0.8, 0.82)]
FABRIC = [(0.12, 0.12, 0.13), (0.35, 0.36, 0.38), (0.15, 0.25, 0.55), (0.6, 0.12, 0.1), (0.2, 0.45, 0.3)]
PLASTIC = [(0.8, 0.1, 0.1), (0.1, 0.3, 0.75), (0.95, 0.8, 0.1), (0.1, 0.55, 0.2), (0.9, 0.9, 0.88), (0.1, 0.1, 0.1)]

# ---------------------------------------------------------------- builders
# Frames: z up from the floor, roughly centred in x, y (sim.world.objects re-centres).


def chair(rng: np.random.Generator, k: float) -> list[Piece]:
    """Four legs, seat, backrest with horizontal slats or a solid panel; faces +x."""
    w, d = k * _u(rng, 0.40, 0.50), k * _u(rng, 0.40, 0.48)
    hs, hb = k * _u(rng, 0.42, 0.48), k * _u(rng, 0.36, 0.44)
    t, st = k * _u(rng, 0.028, 0.04), k * _u(rng, 0.025, 0.045)
    round_legs, slats = bool(rng.random() < 0.4), int(rng.integers(0, 4))  # 0 slats: panel
    frame_c, seat_c = _color(rng, METAL if round_legs else WOOD), _color(rng, WOOD + FABRIC)
    legs = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (d / 2 - t / 2), sy * (w / 2 - t / 2)
            top = hs + hb if sx < 0 else hs - st
            legs.append(_cyl(t / 2, 0.0, top, (x, y), 12) if round_legs else _box((t, t, top), (x, y, top / 2)))
    rz = 0.12 * k
    legs += [_box((d - 2 * t, 0.6 * t, 0.6 * t), (0.0, sy * (w / 2 - t / 2), rz)) for sy in (-1, 1)]
    seat = [_box((d, w, st), (0.0, 0.0, hs - st / 2))]
    bx = -(d / 2 - t / 2)
    if slats == 0:
        ph = 0.55 * hb
        seat.append(_box((0.6 * t, w - 2 * t, ph), (bx, 0.0, hs + hb - 0.02 * k - ph / 2)))
    else:
        sh = 0.35 * hb / slats
        for i in range(slats):
            z = hs + hb - 0.03 * k - sh / 2 - i * 1.8 * sh
            seat.append(_box((0.6 * t, w - 2 * t, sh), (bx, 0.0, z)))
    return [Piece("frame", legs, frame_c, 0.5 if round_legs else 0.7, 0.8 if round_legs else 0.0), Piece("seat", seat, seat_c, main=True)]


def office_chair(rng: np.random.Generator, k: float) -> list[Piece]:
    """5-star base with casters, gas column, padded seat and tilted backrest."""
    L, hs = k * _u(rng, 0.27, 0.33), k * _u(rng, 0.44, 0.54)
    sw, sd = k * _u(rng, 0.45, 0.52), k * _u(rng, 0.43, 0.50)
    bw, bh = k * _u(rng, 0.40, 0.48), k * _u(rng, 0.42, 0.58)
    tilt, arms = _u(rng, 0.05, 0.25), bool(rng.random() < 0.5)
    base_c, pad_c = _color(rng, METAL), _color(rng, FABRIC)
    cr = 0.025 * k
    base, wheels = [], []
    for i in range(5):
        R = rot_z(2 * np.pi * i / 5)
        base.append(_box((L, 0.045 * k, 0.035 * k), R @ [L / 2, 0, 2 * cr + 0.03 * k], R))
        base.append(_box((0.02 * k, 0.02 * k, 0.035 * k), R @ [L - 0.01 * k, 0, 2 * cr + 0.005 * k], R))
        wheels.append(
            fast_cylinder(cr, 0.022 * k, sections=12, transform=tf(R @ rot_x(np.pi / 2) @ rot_z(np.pi / 12), R @ [L - 0.01 * k, 0, cr]))
        )
    base.append(_cyl(0.045 * k, 2 * cr + 0.01 * k, 2 * cr + 0.07 * k))
    base.append(_cyl(0.03 * k, 2 * cr + 0.07 * k, hs - 0.08 * k, sections=16))
    base.append(_box((0.22 * k, 0.18 * k, 0.03 * k), (0.0, 0.0, hs - 0.085 * k)))
    pad = [_prism(_rounded_rect(sd, sw, 0.06 * k), hs - 0.07 * k, hs)]
    # backrest: support bar from under the seat up the back, then a padded panel
    bx = -sd / 2 - 0.02 * k
    base.append(_box((0.03 * k, 0.06 * k, 0.03 * k), (-sd / 4 - 0.01 * k, 0.0, hs - 0.085 * k)))
    base.append(_box((0.03 * k, 0.06 * k, 0.25 * k), (bx, 0.0, hs - 0.085 * k + 0.11 * k)))
    Rb = rot_y(-tilt) @ np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # width->y, height->z
    pad.append(_prism(_rounded_rect(bw, bh, 0.08 * k), -0.03 * k, 0.03 * k, tf(Rb, (bx, 0.0, hs + 0.05 * k + bh / 2))))
    if arms:
        for sy in (-1, 1):
            y = sy * (sw / 2 - 0.02 * k)
            base.append(_box((0.03 * k, 0.025 * k, 0.2 * k), (-0.05 * k, y, hs + 0.1 * k)))
            pad.append(_box((0.24 * k, 0.06 * k, 0.03 * k), (-0.02 * k, y, hs + 0.2 * k)))
    return [
        Piece("base", base, base_c, 0.4, 0.7),
        Piece("casters", wheels, (0.08, 0.08, 0.08), 0.6),
        Piece("padding", pad, pad_c, 0.9, main=True),
    ]


def trash_can(rng: np.random.Generator, k: float) -> list[Piece]:
    """Open tapered bin with a rolled rim; the hollow inside is visible from above."""
    rb, h = k * _u(rng, 0.13, 0.17), k * _u(rng, 0.45, 0.68)
    rt = rb * _u(rng, 1.1, 1.3)
    c = _color(rng, PLASTIC + METAL)
    z = np.linspace(0.0, h, 5)
    outer = np.c_[rb + (rt - rb) * z / h, z]
    outer[0, 0] -= 0.01 * k  # chamfered foot
    return [Piece("bin", [_shell(outer, 0.008 * k, 24, lip=0.008 * k)], c, 0.5, main=True)]


def pipe(rng: np.random.Generator, k: float) -> list[Piece]:
    """Hollow cylinder lying on its side along x, a flat facet on the floor."""
    ro, L = k * _u(rng, 0.05, 0.16), k * _u(rng, 0.6, 1.4)
    ri = ro - k * _u(rng, 0.006, 0.02)
    c = _color(rng, [(0.55, 0.56, 0.58), (0.9, 0.45, 0.1), (0.92, 0.92, 0.9), (0.1, 0.1, 0.1), (0.45, 0.25, 0.15)])
    n = 24
    m = _revolve(np.array([[ri, 0.0], [ro, 0.0], [ro, L], [ri, L]]), n)
    m.apply_transform(tf(rot_y(np.pi / 2) @ rot_z(np.pi / n), (-L / 2, 0.0, 0.0)))
    return [Piece("pipe", [m], c, 0.6, main=True)]


def demijohn(rng: np.random.Generator, k: float) -> list[Piece]:
    """Big glass bottle: round body, shoulder, narrow neck; sometimes in a wicker jacket."""
    R, rn = k * _u(rng, 0.15, 0.21), k * _u(rng, 0.018, 0.03)
    squash, neck = _u(rng, 0.95, 1.25), k * _u(rng, 0.06, 0.12)
    wicker = bool(rng.random() < 0.4)
    glass_c = _color(rng, [(0.2, 0.45, 0.25), (0.55, 0.35, 0.12), (0.75, 0.85, 0.8)])
    wick_c = _color(rng, [(0.6, 0.45, 0.25), (0.45, 0.3, 0.15)])
    a = np.linspace(-0.42 * np.pi, 0.5 * np.pi, 18)
    Hb = R * squash
    zc = Hb * np.sin(0.42 * np.pi)
    body = np.c_[R * np.cos(a), zc + Hb * np.sin(a)]
    body[-1, 0] = rn  # shoulder ends at the neck radius
    top = body[-1, 1]
    prof = np.vstack(
        [
            [[0.0, 0.0]],
            body,
            [[rn, top + neck], [rn * 1.35, top + neck], [rn * 1.35, top + neck + 0.015 * k], [0.0, top + neck + 0.015 * k]],
        ]
    )
    parts = [Piece("glass", [_revolve(prof, 24)], glass_c, 0.1, main=True)]
    if wicker:
        sel = body[body[:, 1] <= zc + 0.3 * Hb]
        wp = np.vstack([[[0.0, 0.0]], np.c_[sel[:, 0] + 0.008 * k, sel[:, 1]], [[0.0, sel[-1, 1]]]])
        parts.append(Piece("wicker", [_revolve(wp, 24)], wick_c, 0.95))
    return parts


def bucket(rng: np.random.Generator, k: float) -> list[Piece]:
    """Tapered open bucket with a rim and a wire handle at a random swing angle."""
    rb, h = k * _u(rng, 0.1, 0.13), k * _u(rng, 0.24, 0.32)
    rt = rb * _u(rng, 1.12, 1.3)
    swing = _u(rng, -1.4, 1.4)
    c, hc = _color(rng, PLASTIC + METAL[:1]), _color(rng, METAL)
    outer = np.array([[rb - 0.006 * k, 0.0], [rb, 0.006 * k], [rt, h]])
    body = _shell(outer, 0.005 * k, 24, lip=0.006 * k)
    a = np.linspace(0.0, np.pi, 16)
    hz = h - 0.03 * k
    arc = np.c_[rt * np.cos(a), np.zeros_like(a), 0.9 * rt * np.sin(a)]
    handle = _tube(arc, 0.004 * k, np.array([0.0, 1.0, 0.0]), 8)
    handle.apply_transform(tf(rot_x(swing), (0.0, 0.0, hz)))
    return [Piece("bucket", [body], c, 0.5, main=True), Piece("handle", [handle], hc, 0.4, 0.8)]


def box(rng: np.random.Generator, k: float) -> list[Piece]:
    """Cardboard box: taped shut, or open with its four flaps folded outward."""
    w, d, h = k * _u(rng, 0.3, 0.6), k * _u(rng, 0.25, 0.45), k * _u(rng, 0.2, 0.5)
    is_open = bool(rng.random() < 0.5)
    flap_a = rng.uniform(0.35, 1.75, 4)
    c = _color(rng, [(0.66, 0.5, 0.33), (0.58, 0.42, 0.26), (0.75, 0.62, 0.45), (0.9, 0.9, 0.88)], 0.03)
    tape_c = _color(rng, [(0.8, 0.68, 0.45), (0.85, 0.85, 0.8)], 0.02)
    t = 0.006 * k
    if not is_open:
        return [
            Piece("box", [_box((w, d, h), (0.0, 0.0, h / 2))], c, 0.9, main=True),
            Piece("tape", [_box((w + 0.002 * k, 0.05 * k, 0.002 * k), (0.0, 0.0, h + 0.001 * k))], tape_c, 0.3),
        ]
    walls = [
        _box((w, d, t), (0.0, 0.0, t / 2)),
        _box((w, t, h), (0.0, d / 2 - t / 2, h / 2)),
        _box((w, t, h), (0.0, -d / 2 + t / 2, h / 2)),
        _box((t, d - 2 * t, h), (w / 2 - t / 2, 0.0, h / 2)),
        _box((t, d - 2 * t, h), (-w / 2 + t / 2, 0.0, h / 2)),
    ]
    fl = d / 2  # regular slotted carton: every flap is half the depth
    flaps = [
        ((0.0, d / 2, h), rot_x(-flap_a[0]), (w, t, fl)),
        ((0.0, -d / 2, h), rot_x(flap_a[1]), (w, t, fl)),
        ((w / 2, 0.0, h), rot_y(flap_a[2]), (t, d, fl)),
        ((-w / 2, 0.0, h), rot_y(-flap_a[3]), (t, d, fl)),
    ]
    walls += [_box(ext, np.asarray(hinge) + Rf @ [0.0, 0.0, fl / 2], Rf) for hinge, Rf, ext in flaps]
    return [Piece("box", walls, c, 0.9, main=True)]


def ball(rng: np.random.Generator, k: float) -> list[Piece]:
    """Sphere of 0.2-0.3 m diameter, resting on a facet."""
    r = k * _u(rng, 0.1, 0.15)
    c = _color(rng, PLASTIC + [(0.95, 0.5, 0.1)])
    m = trimesh.creation.icosphere(subdivisions=3, radius=r)
    R = trimesh.geometry.align_vectors(m.face_normals[0], [0.0, 0.0, -1.0])
    m.apply_transform(R)
    return [Piece("ball", [m], c, 0.45, main=True)]


def stool(rng: np.random.Generator, k: float) -> list[Piece]:
    """Round seat on three or four splayed legs joined by a ring of rungs."""
    rs, hs = k * _u(rng, 0.15, 0.2), k * _u(rng, 0.45, 0.75)
    st, n = k * _u(rng, 0.03, 0.05), int(rng.integers(3, 5))
    splay, lr = _u(rng, 1.1, 1.35), k * _u(rng, 0.013, 0.02)
    metal = bool(rng.random() < 0.4)
    leg_c, seat_c = _color(rng, METAL if metal else WOOD), _color(rng, WOOD + FABRIC)
    rt = 0.75 * rs
    rb = rt * splay
    leg0 = _rod(np.array([rb, 0.0, 0.0]), np.array([rt, 0.0, hs - st]), lr)
    leg0.apply_translation([0.0, 0.0, -leg0.bounds[0, 2]])
    zr = 0.35 * hs
    rr = rb + (rt - rb) * zr / (hs - st)
    legs = []
    for i in range(n):
        R = rot_z(2 * np.pi * i / n)
        legs.append(leg0.copy().apply_transform(tf(R)))
        p0, p1 = R @ [rr, 0.0, zr], rot_z(2 * np.pi / n) @ R @ [rr, 0.0, zr]
        legs.append(_rod(p0, p1, 0.7 * lr, 8))
    seat = [_cyl(rs, hs - st, hs, sections=24)]
    return [Piece("legs", legs, leg_c, 0.5 if metal else 0.7, 0.8 if metal else 0.0), Piece("seat", seat, seat_c, main=True)]


def traffic_cone(rng: np.random.Generator, k: float) -> list[Piece]:
    """Tapered cone with two reflective white bands on a square rubber base."""
    h = k * _u(rng, 0.45, 0.75)
    side, rb = h * _u(rng, 0.52, 0.6), h * _u(rng, 0.2, 0.24)
    c = _color(rng, [(1.0, 0.35, 0.05), (0.95, 0.25, 0.05), (1.0, 0.5, 0.0)], 0.03)
    base_c = _color(rng, [(0.1, 0.1, 0.1), (1.0, 0.35, 0.05)], 0.02)
    bt, rtop = 0.035 * h, 0.12 * rb
    base = _prism(_rounded_rect(side, side, 0.15 * side), 0.0, bt)
    zs = np.array([bt, 0.45, 0.57, 0.67, 0.77, 1.0]) * np.r_[1.0, np.full(5, h)]
    r = rb + (rtop - rb) * (zs - bt) / (h - bt)
    bands = [_revolve(np.array([[0.0, zs[i]], [r[i], zs[i]], [r[i + 1], zs[i + 1]], [0.0, zs[i + 1]]]), 24) for i in range(5)]
    return [
        Piece("base", [base], base_c, 0.9),
        Piece("cone", bands[0::2], c, 0.6, main=True),
        Piece("bands", bands[1::2], (0.95, 0.95, 0.95), 0.3),
    ]


def lamp(rng: np.random.Generator, k: float) -> list[Piece]:
    """Floor lamp: bevelled disc base, thin pole, open fabric shade, bulb."""
    rbase, h = k * _u(rng, 0.12, 0.16), k * _u(rng, 1.4, 1.8)
    s_bot, s_h = k * _u(rng, 0.17, 0.23), k * _u(rng, 0.2, 0.3)
    s_top = s_bot * _u(rng, 0.6, 0.85)
    metal_c, shade_c = _color(rng, METAL), _color(rng, [(0.95, 0.93, 0.86), (0.85, 0.78, 0.62), (0.15, 0.15, 0.15), (0.6, 0.15, 0.12)])
    bt = 0.03 * k
    base = _revolve(np.array([[0.0, 0.0], [rbase, 0.0], [rbase, 0.4 * bt], [0.7 * rbase, bt], [0.0, bt]]), 24)
    z0 = h - s_h
    pole = _cyl(0.012 * k, bt, z0 + 0.35 * s_h, sections=12)
    t = 0.004 * k
    shade = _revolve(np.array([[s_bot - t, z0], [s_bot, z0], [s_top, h], [s_top - t, h]]), 24)
    bulb = trimesh.creation.icosphere(1, radius=0.04 * k).apply_translation([0.0, 0.0, z0 + 0.35 * s_h + 0.04 * k])
    return [
        Piece("metal", [base, pole], metal_c, 0.35, 0.9),
        Piece("shade", [shade], shade_c, 0.9, main=True),
        Piece("bulb", [bulb], (1.0, 0.97, 0.85), 0.2),
    ]


def bottle(rng: np.random.Generator, k: float) -> list[Piece]:
    """Bottle from a revolved profile (punted base, body, shoulder, neck) with a cap."""
    h, rb = k * _u(rng, 0.25, 0.34), k * _u(rng, 0.034, 0.045)
    rn, body = k * _u(rng, 0.012, 0.016), _u(rng, 0.5, 0.65)
    c = _color(rng, [(0.15, 0.4, 0.2), (0.4, 0.22, 0.08), (0.7, 0.85, 0.9), (0.2, 0.4, 0.75)])
    cap_c = _color(rng, [(0.8, 0.75, 0.2), (0.85, 0.1, 0.1), (0.9, 0.9, 0.9), (0.1, 0.1, 0.1)])
    cap_h = 0.03 * k
    hb, hn = body * h, h - cap_h
    a = np.linspace(0.0, np.pi / 2, 8)
    sh_z = hb + (0.72 * (hn - hb)) * np.sin(a)
    sh_r = rn + (rb - rn) * np.cos(a) ** 1.5
    prof = np.vstack(
        [[[0.0, 0.004 * k], [0.6 * rb, 0.0], [rb - 0.003 * k, 0.0], [rb, 0.004 * k]], np.c_[sh_r, sh_z], [[rn, hn], [0.0, hn]]]
    )
    glass = _revolve(prof, 20)
    cap = _cyl(rn * 1.15, hn, h, sections=16)
    return [Piece("bottle", [glass], c, 0.12, main=True), Piece("cap", [cap], cap_c, 0.5)]


def tire(rng: np.random.Generator, k: float) -> list[Piece]:
    """Car tyre lying flat: a revolved rounded-rectangle section around a hole."""
    ro, wd = k * _u(rng, 0.28, 0.36), k * _u(rng, 0.16, 0.24)
    ri = ro * _u(rng, 0.52, 0.62)
    c = _color(rng, [(0.07, 0.07, 0.07), (0.12, 0.12, 0.12)], 0.01)
    sect = _rounded_rect(ro - ri, wd, 0.3 * wd, 3) + [(ro + ri) / 2, wd / 2]
    return [Piece("tire", [_revolve(sect, 24)], c, 0.95, main=True)]


BUILDERS: dict[str, Callable[[np.random.Generator, float], list[Piece]]] = {
    "chair": chair,
    "office_chair": office_chair,
    "trash_can": trash_can,
    "pipe": pipe,
    "demijohn": demijohn,
    "bucket": bucket,
    "box": box,
    "ball": ball,
    "stool": stool,
    "traffic_cone": traffic_cone,
    "lamp": lamp,
    "bottle": bottle,
    "tire": tire,
}

# Upper bounds on the footprint radius at k = 1 (the re-centred xy extent),
# from the top of each sampling range above, with a few millimetres of slack.
RADIUS_BOUND: dict[str, float] = {
    "chair": float(np.hypot(0.48 / 2, 0.50 / 2)) + 0.005,
    "office_chair": float(np.hypot(0.40, 0.34)),  # star arm (0.34) to tilted backrest (0.46) in x, star in y
    "trash_can": 0.17 * 1.3 + 0.01 + 0.005,
    "pipe": float(np.hypot(1.4 / 2, 0.16)) + 0.005,
    "demijohn": 0.21 + 0.01 + 0.005,
    "bucket": 0.13 * 1.3 + 0.012,
    "box": float(np.hypot(0.6 / 2 + 0.45 / 2, 0.45)) + 0.01,
    "ball": 0.15 + 0.002,
    "stool": 0.2 * 0.75 * 1.35 + 0.02 + 0.015,  # splayed feet + re-centring shift
    "traffic_cone": float(np.hypot(0.75 * 0.6 / 2, 0.75 * 0.6 / 2)) + 0.002,
    "lamp": 0.23 + 0.002,
    "bottle": 0.045 + 0.002,
    "tire": 0.36 + 0.002,
}
