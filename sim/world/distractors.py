"""Distractors: random tall clutter made of primitives, for domain randomisation of detector data.

The "train" sampler keeps four object classes (lamp among them) out so that the held-out set
measures generalisation. Its nine classes are all low and compact, so a detector trained on them
never learns that a tall, thin, upright thing in the middle of the room is *not* a person: on
held-out frames a floor lamp outscores the arm of a person seen from close by. Distractors teach
that without showing the held-out classes: posts, columns, coat racks, plants and stacks built from
random primitives in random colours. None of them is a floor-object class (``sim.world.objects.CLASSES``):
they are never pointed at and never learned; scenes name them like classes
(``distractor_post`` ...) so that a scene file reproduces them.

``shade`` is a floor light, a pole with a shade (open frustum, drum, dome, globe or uplight bowl) in
any colour: without it the detector had never seen anything tall with a head-like top that is not a
person, and held-out lamps cost it (docs/experiment-log.md). Showing the family is domain
randomisation, not the test object: the held-out ``lamp``
class (its mesh, fixed proportions and palette, and being pointed at) stays out of training, and
the model manifest reports the held-out figures with and without a lamp in view. The ``shade``
kind is drawn only by the ``train-shades`` preset, so "train-clutter" data keeps its bytes.
Still left out: anything human-like (a mannequin would be a negative with a person's shape).
"""

from __future__ import annotations

import colorsys

import numpy as np
import trimesh

from sim.transforms import rot_z
from sim.world.object_shapes import Piece, _box, _cyl, _revolve, _rod, _u

Color = tuple[float, float, float]

PREFIX = "distractor_"


def _any_color(rng: np.random.Generator) -> Color:
    """Any hue; saturation and value over most of their range (domain randomisation)."""
    r, g, b = colorsys.hsv_to_rgb(float(rng.uniform()), float(rng.uniform(0.0, 0.9)), float(rng.uniform(0.08, 0.95)))
    return (float(r), float(g), float(b))


def _material(rng: np.random.Generator) -> tuple[float, float]:
    """(roughness, metallic)."""
    metal = bool(rng.random() < 0.3)
    return (_u(rng, 0.2, 0.5), 0.8) if metal else (_u(rng, 0.5, 0.95), 0.0)


def _top(rng: np.random.Generator, z: float, k: float) -> list[trimesh.Trimesh]:
    """A closed solid on top of a pole at height z: sphere, box, flat disc, closed cylinder or nothing."""
    kind = int(rng.integers(5))
    if kind == 0:
        r = k * _u(rng, 0.05, 0.18)
        return [trimesh.creation.icosphere(1, radius=r).apply_translation([0.0, 0.0, z + 0.8 * r])]
    if kind == 1:
        e = (k * _u(rng, 0.08, 0.32), k * _u(rng, 0.08, 0.32), k * _u(rng, 0.05, 0.3))
        return [_box(e, (0.0, 0.0, z + e[2] / 2))]
    if kind == 2:
        return [_cyl(k * _u(rng, 0.1, 0.25), z, z + k * _u(rng, 0.015, 0.04), sections=20)]
    if kind == 3:
        return [_cyl(k * _u(rng, 0.04, 0.12), z, z + k * _u(rng, 0.1, 0.35), sections=16)]
    return []


def _base(rng: np.random.Generator, k: float) -> tuple[list[trimesh.Trimesh], float]:
    """A disc, a square plate or three feet; returns the meshes and the base's height."""
    kind = int(rng.integers(3))
    if kind == 0:
        t = k * _u(rng, 0.015, 0.04)
        return [_cyl(k * _u(rng, 0.1, 0.2), 0.0, t, sections=20)], t
    if kind == 1:
        s, t = k * _u(rng, 0.2, 0.35), k * _u(rng, 0.015, 0.04)
        return [_box((s, s, t), (0.0, 0.0, t / 2))], t
    L, r, h = k * _u(rng, 0.18, 0.28), k * _u(rng, 0.01, 0.02), k * _u(rng, 0.05, 0.15)
    return [_rod(rot_z(2 * np.pi * i / 3) @ np.array([L, 0.0, 0.0]), np.array([0.0, 0.0, h]), r, 8) for i in range(3)], h


def post(rng: np.random.Generator, k: float) -> list[Piece]:
    """A thin pole (0.9-2.0 m) on a base, with a closed solid on top or none."""
    base, zb = _base(rng, k)
    h, r = k * _u(rng, 0.9, 2.0), k * _u(rng, 0.008, 0.04)
    pole = _cyl(r, zb * 0.5, h, sections=12)
    top = _top(rng, h, k)
    m1, m2 = _material(rng), _material(rng)
    return [Piece("pole", base + [pole], _any_color(rng), *m1, main=True)] + ([Piece("top", top, _any_color(rng), *m2)] if top else [])


def column(rng: np.random.Generator, k: float) -> list[Piece]:
    """A solid column (0.6-2.0 m): box, cylinder or tapered solid of revolution."""
    h, w = k * _u(rng, 0.6, 2.0), k * _u(rng, 0.08, 0.35)
    kind = int(rng.integers(3))
    if kind == 0:
        m = _box((w, w * _u(rng, 0.5, 1.0), h), (0.0, 0.0, h / 2))
    elif kind == 1:
        m = _cyl(w / 2, 0.0, h, sections=20)
    else:
        rt = w / 2 * _u(rng, 0.3, 1.0)
        zm, rm = h * _u(rng, 0.3, 0.7), w / 2 * _u(rng, 0.6, 1.0)
        m = _revolve(np.array([[0.0, 0.0], [w / 2, 0.0], [rm, zm], [rt, h], [0.0, h]]), 20)
    return [Piece("column", [m], _any_color(rng), *_material(rng), main=True)]


def rack(rng: np.random.Generator, k: float) -> list[Piece]:
    """A coat rack: a pole on three feet with 3-6 arms sloping up near the top, some with a hanging block."""
    h = k * _u(rng, 1.4, 1.95)
    L, fr = k * _u(rng, 0.18, 0.28), k * _u(rng, 0.01, 0.02)
    frame = [_rod(rot_z(2 * np.pi * i / 3) @ np.array([L, 0.0, 0.0]), np.array([0.0, 0.0, 0.12 * k]), fr, 8) for i in range(3)]
    frame.append(_cyl(k * _u(rng, 0.012, 0.03), 0.0, h, sections=12))
    hung: list[trimesh.Trimesh] = []
    n, a0 = int(rng.integers(3, 7)), float(rng.uniform(0, 2 * np.pi))
    for i in range(n):
        R = rot_z(a0 + 2 * np.pi * i / n)
        z0, ln, up = h - k * _u(rng, 0.05, 0.3), k * _u(rng, 0.1, 0.25), _u(rng, 0.2, 0.9)
        p1 = R @ np.array([ln * np.cos(up), 0.0, 0.0]) + [0.0, 0.0, z0 + ln * np.sin(up)]
        frame.append(_rod(np.array([0.0, 0.0, z0]), p1, k * _u(rng, 0.006, 0.015), 8))
        if rng.random() < 0.4:
            e = (k * _u(rng, 0.05, 0.15), k * _u(rng, 0.2, 0.4), k * _u(rng, 0.3, 0.8))
            c = R @ np.array([0.6 * ln, 0.0, 0.0])
            hung.append(_box(e, (c[0], c[1], max(e[2] / 2, z0 - e[2] / 2))))
    out = [Piece("frame", frame, _any_color(rng), *_material(rng), main=True)]
    return out + ([Piece("hung", hung, _any_color(rng), _u(rng, 0.7, 1.0))] if hung else [])


def plant(rng: np.random.Generator, k: float) -> list[Piece]:
    """A pot with a stem and 3-8 ellipsoid blobs of foliage, 0.6-1.9 m in all."""
    ph, pr = k * _u(rng, 0.2, 0.45), k * _u(rng, 0.1, 0.2)
    pot = _revolve(np.array([[0.0, 0.0], [0.75 * pr, 0.0], [pr, ph], [0.0, ph]]), 20)
    h = ph + k * _u(rng, 0.3, 1.4)
    stem = _cyl(k * _u(rng, 0.01, 0.03), ph * 0.5, h, sections=10)
    blobs = []
    for _ in range(int(rng.integers(3, 9))):
        r = k * _u(rng, 0.06, 0.18)
        s = trimesh.creation.icosphere(1, radius=1.0)
        s.apply_scale([r, r * _u(rng, 0.6, 1.0), r * _u(rng, 0.6, 1.4)])
        a, d = float(rng.uniform(0, 2 * np.pi)), k * _u(rng, 0.0, 0.2)
        s.apply_translation([d * np.cos(a), d * np.sin(a), h - k * _u(rng, 0.0, 0.4)])
        blobs.append(s)
    leaf = colorsys.hsv_to_rgb(
        float(rng.uniform(0.15, 0.45)) if rng.random() < 0.7 else float(rng.uniform()),
        float(rng.uniform(0.3, 0.9)),
        float(rng.uniform(0.15, 0.7)),
    )
    return [
        Piece("pot", [pot], _any_color(rng), *_material(rng), main=True),
        Piece("stem", [stem], _any_color(rng), 0.8),
        Piece("leaves", blobs, (float(leaf[0]), float(leaf[1]), float(leaf[2])), 0.85),
    ]


def stack(rng: np.random.Generator, k: float) -> list[Piece]:
    """2-4 boxes or drums stacked, each in its own colour, up to about 1.9 m."""
    pieces, z = [], 0.0
    for i in range(int(rng.integers(2, 5))):
        h, w = k * _u(rng, 0.15, 0.5), k * _u(rng, 0.15, 0.45) * (0.85**i)
        m = _box((w, w * _u(rng, 0.6, 1.0), h), (0.0, 0.0, z + h / 2)) if rng.random() < 0.6 else _cyl(w / 2, z, z + h, sections=20)
        m.apply_transform(np.block([[rot_z(float(rng.uniform(0, np.pi))), np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
        pieces.append(Piece(f"layer{i}", [m], _any_color(rng), *_material(rng), main=(i == 0)))
        z += h
    return pieces


def shade(rng: np.random.Generator, k: float) -> list[Piece]:
    """A floor light: a thin pole (0.9-2.0 m) on a base carrying a shade whose top is up to 0.36 m above the
    pole's end: an open frustum (cone, drum or uplight bowl), a dome open at the bottom, or a closed globe."""
    base, zb = _base(rng, k)
    h, r = k * _u(rng, 0.9, 2.0), k * _u(rng, 0.008, 0.03)
    pole = _cyl(r, zb * 0.5, h, sections=12)
    kind = int(rng.integers(3))
    rs, t = k * _u(rng, 0.08, 0.27), 0.004 * k
    if kind == 0:  # open frustum: the bottom ring's radius rs, the top's 0.4-1.0 x rs (or the other way up)
        sh = k * _u(rng, 0.12, 0.4)
        r0, r1 = rs, rs * _u(rng, 0.4, 1.0)
        if rng.random() < 0.3:
            r0, r1 = r1, r0
        z0 = h - sh * _u(rng, 0.2, 0.8)
        m = _revolve(np.array([[r0 - t, z0], [r0, z0], [r1, z0 + sh], [r1 - t, z0 + sh]]), 24)
    elif kind == 1:  # dome, open at the bottom, its crown just above the pole
        a = np.linspace(0.0, np.pi / 2, 8)
        z0 = h - rs * _u(rng, 0.5, 0.9)
        outer = np.c_[rs * np.cos(a), z0 + rs * np.sin(a)]
        inner = np.c_[(rs - t) * np.cos(a[::-1]), z0 + (rs - t) * np.sin(a[::-1])]
        m = _revolve(np.vstack([outer[:-1], [[0.0, z0 + rs]], [[0.0, z0 + rs - t]], inner[1:]]), 24)
    else:  # closed globe on the pole's end
        rs = min(rs, 0.2 * k)
        m = trimesh.creation.icosphere(2, radius=rs).apply_translation([0.0, 0.0, h + 0.8 * rs])
    m1 = _material(rng)
    return [Piece("pole", base + [pole], _any_color(rng), *m1, main=True), Piece("shade", [m], _any_color(rng), _u(rng, 0.5, 0.95))]


BUILDERS = {
    PREFIX + "post": post,
    PREFIX + "column": column,
    PREFIX + "rack": rack,
    PREFIX + "plant": plant,
    PREFIX + "stack": stack,
    PREFIX + "shade": shade,
}

#: Upper bounds on the footprint radius at k = 1. With R the largest xy distance of any vertex
#: from the builder's axis (from the top of the ranges above), the re-centred bounding box fits in
#: [-R, R]^2, so sqrt(2) R bounds every vertex's distance from its centre.
_R = {
    "post": 0.28,
    "column": float(np.hypot(0.175, 0.175)),
    "rack": 0.15 + float(np.hypot(0.075, 0.2)),
    "plant": 0.2 + 0.18,
    "stack": float(np.hypot(0.225, 0.225)),
    "shade": 0.28,
}  # feet; box; hung block; blobs; turned box; feet (the shade's 0.27 is less)
RADIUS_BOUND: dict[str, float] = {PREFIX + n: float(np.sqrt(2.0) * r) + 0.005 for n, r in _R.items()}

#: The distractor kinds, as scene class names.
DISTRACTORS: tuple[str, ...] = tuple(BUILDERS)
#: The floor light, drawn only by the "train-shades" preset.
SHADE = PREFIX + "shade"
#: The kinds the "train-clutter" preset draws from (all but ``shade``, which came later: its data keeps its bytes).
CLUTTER_KINDS: tuple[str, ...] = tuple(c for c in DISTRACTORS if c != SHADE)
