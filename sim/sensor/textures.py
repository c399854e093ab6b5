"""Procedural surface textures for the room: floors (wood, carpet, tiles, concrete) and walls (paint,
wallpaper, panels).

Every texture is generated with vectorised numpy (and ``cv2.resize`` for smooth noise) from an explicit
``numpy.random.Generator``, so the same seed gives the same bytes in any process; nothing is downloaded.
A texture is an sRGB uint8 (S, S, 3) image whose mean is about the surface's base colour (the scene's
``floor_color`` / ``wall_color``): the kind gives the pattern, the scene the colour. Each tiles seamlessly
(the renderer repeats it) and covers :func:`period` metres of surface per repeat. RGB only: the alpha
channel of a frame carries instance ids, and a texture must never touch it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

FLOOR_TEXTURES: tuple[str, ...] = ("wood", "carpet", "tiles", "concrete")
WALL_TEXTURES: tuple[str, ...] = ("paint", "wallpaper", "panels")
TEXTURE_SIZE = 512  # texels per side (2-4 mm a texel on the floor: about a Kinect pixel at 2 m)

# metres of surface covered by one repeat of the texture
_PERIOD = {"wood": 2.0, "carpet": 1.0, "tiles": 2.0, "concrete": 2.0, "paint": 2.0, "wallpaper": 1.0, "panels": 2.4}

Color = tuple[float, float, float]


def period(kind: str) -> float:
    """Metres of surface one repeat of a ``kind`` texture covers (the UV scale)."""
    if kind not in _PERIOD:
        raise ValueError(f"unknown texture kind {kind!r} (floors: {', '.join(FLOOR_TEXTURES)}; walls: {', '.join(WALL_TEXTURES)})")
    return _PERIOD[kind]


def _noise(rng: np.random.Generator, size: int, cells_u: int, cells_v: int | None = None) -> np.ndarray:
    """Smooth periodic value noise in [0, 1], float32 (size, size): a random (cells_v, cells_u) grid
    padded by wrapping and upsampled bicubically (to at most 8 texels a cell, then linearly to ``size``,
    again through a wrapped border), so the result tiles seamlessly."""
    cv = cells_u if cells_v is None else cells_v
    grid = rng.random((cv, cells_u), dtype=np.float32)
    pad = 2
    big = np.pad(grid, pad, mode="wrap")
    su, sv = min(size, cells_u * 8) // cells_u, min(size, cv * 8) // cv
    up = cv2.resize(big, (big.shape[1] * su, big.shape[0] * sv), interpolation=cv2.INTER_CUBIC)
    out = up[pad * sv : pad * sv + cv * sv, pad * su : pad * su + cells_u * su]
    ku, kv = size // out.shape[1], size // out.shape[0]
    if ku > 1 or kv > 1:
        ring = np.pad(out, 1, mode="wrap")
        up = cv2.resize(ring, (ring.shape[1] * ku, ring.shape[0] * kv), interpolation=cv2.INTER_LINEAR)
        out = up[kv : kv + size, ku : ku + size]
    return np.clip(out, 0.0, 1.0)


def _fbm(rng: np.random.Generator, size: int, base_cells: int, octaves: int) -> np.ndarray:
    """Sum of ``octaves`` noise layers (cells doubling, weights halving), rescaled to [0, 1]."""
    out = np.zeros((size, size), np.float32)
    total = 0.0
    for k in range(octaves):
        w = 0.5**k
        out += np.float32(w) * _noise(rng, size, min(size, base_cells * 2**k))
        total += w
    return out / np.float32(total)


def _tint(rng: np.random.Generator, n: int, spread: float) -> np.ndarray:
    """(n,) float32 brightness factors in 1 +- spread (one per board, tile or panel)."""
    return (1.0 + rng.uniform(-spread, spread, size=n)).astype(np.float32)


def _wood(rng: np.random.Generator, s: int) -> np.ndarray:
    rows = 14  # planks per repeat (about 14 cm wide)
    v = np.arange(s, dtype=np.float32)[:, None]
    row = np.minimum((v * rows / s).astype(np.int32), rows - 1)  # (s, 1)
    offsets = rng.integers(0, s, size=rows)
    half = s // 2  # two boards a row per repeat, joints staggered
    # the texel's column shifted by its row's offset, modulo s, in integers (exact: both terms are below s)
    shifted = np.arange(s, dtype=np.int32)[None, :] + offsets.astype(np.int32)[row]  # (s, s)
    shifted -= np.int32(s) * (shifted >= s)
    second = shifted >= half  # the row's second board
    board = row * 2 + second
    tint = np.take(_tint(rng, rows * 2, 0.14), board)  # (s, s)
    warp = _noise(rng, s, 4, 32)
    phase = np.take(rng.uniform(0, 1, size=rows * 2).astype(np.float32), board)
    grain = 0.5 + 0.5 * np.sin(np.float32(2 * math.pi) * (v * np.float32(rows * 7.0 / s) + 2.5 * warp + phase))
    fine = _noise(rng, s, 64, 256)
    shade = 0.82 + 0.16 * grain + 0.08 * (fine - 0.5)
    gap = ((v * rows / s) % 1.0 < 0.03) | (shifted - np.int32(half) * second < 2)
    shade = np.where(gap, np.float32(0.45), shade)
    return shade * tint


def _carpet(rng: np.random.Generator, s: int) -> np.ndarray:
    fibre: np.ndarray = rng.random((s, s), dtype=np.float32)
    fibre = cv2.GaussianBlur(np.pad(fibre, 4, mode="wrap"), (0, 0), 0.8)[4:-4, 4:-4]  # wrapped: seamless
    mottle = _fbm(rng, s, 4, 3)
    shade = 0.9 + 0.35 * (fibre - 0.5) + 0.12 * (mottle - 0.5)
    return shade


def _tiles(rng: np.random.Generator, s: int) -> np.ndarray:
    n = 5  # 40 cm tiles
    u = np.arange(s, dtype=np.float32)[None, :] * np.float32(n / s)
    v = np.arange(s, dtype=np.float32)[:, None] * np.float32(n / s)
    tile = np.floor(v).astype(np.int32) * n + np.floor(u).astype(np.int32)
    tint = _tint(rng, n * n, 0.05)[tile]
    fine = _fbm(rng, s, 16, 3)
    shade = 0.97 + 0.08 * (fine - 0.5)
    grout = (u % 1.0 < 0.012) | (v % 1.0 < 0.012) | (u % 1.0 > 0.988) | (v % 1.0 > 0.988)
    grout_level = np.float32(rng.choice([0.6, 1.25]))
    return np.where(grout, grout_level, shade * tint)


def _concrete(rng: np.random.Generator, s: int) -> np.ndarray:
    base = _fbm(rng, s, 4, 5)
    stains = _noise(rng, s, 4)
    speck = rng.random((s, s), dtype=np.float32)
    shade = 0.95 + 0.22 * (base - 0.5) - 0.12 * np.maximum(stains - 0.7, 0.0) / 0.3
    shade = np.where(speck > 0.985, shade * 0.75, np.where(speck < 0.01, shade * 1.12, shade))
    return shade


def _paint(rng: np.random.Generator, s: int) -> np.ndarray:
    low = _fbm(rng, s, 2, 3)
    roller = _noise(rng, s, 128, 32)
    shade = 0.98 + 0.1 * (low - 0.5) + 0.05 * (roller - 0.5)
    return shade


def _wallpaper(rng: np.random.Generator, s: int) -> np.ndarray:
    u = np.arange(s, dtype=np.float32)[None, :] / np.float32(s)
    v = np.arange(s, dtype=np.float32)[:, None] / np.float32(s)
    style = int(rng.integers(0, 3))
    accent = np.clip(1.0 + rng.uniform(-0.25, 0.25, size=3), 0.6, 1.3).astype(np.float32) * np.float32(rng.choice([0.8, 1.12]))
    if style == 0:  # stripes: 8 per repeat, two tones
        mask = ((u * 8.0) % 1.0 < 0.5).astype(np.float32)
    elif style == 1:  # dots on a diamond lattice
        n = 6
        du = (u * n) % 1.0 - 0.5
        dv = (v * n) % 1.0 - 0.5
        du2 = ((u * n + 0.5) % 1.0) - 0.5
        dv2 = ((v * n + 0.5) % 1.0) - 0.5
        r = np.minimum(du * du + dv * dv, du2 * du2 + dv2 * dv2)
        mask = np.clip((0.02 - r) / 0.006, 0.0, 1.0)
    else:  # damask-like: a smooth trellis of sine lobes
        w = np.sin(np.float32(2 * math.pi * 4) * u) * np.sin(np.float32(2 * math.pi * 4) * v)
        mask = np.clip((np.abs(w) - 0.55) / 0.15, 0.0, 1.0)
    paper = 0.98 + 0.03 * (_noise(rng, s, 64) - 0.5)
    # paper * (1 + mask * (accent - 1)) per channel, on (3, s, s) planes (a trailing axis of 3 is slow to
    # broadcast over), seen as (s, s, 3)
    out = np.empty((3, s, s), np.float32)
    for c, a in enumerate(accent - 1.0):
        np.multiply(paper, 1.0 + mask * a, out=out[c])
    return out.transpose(1, 2, 0)


def _panels(rng: np.random.Generator, s: int) -> np.ndarray:
    n = 4  # 60 cm panels
    u = np.arange(s, dtype=np.float32)[None, :] * np.float32(n / s)
    f = np.broadcast_to(u % 1.0, (s, s))
    panel = np.broadcast_to(np.floor(u).astype(np.int32), (s, s))
    tint = _tint(rng, n, 0.04)[panel]
    grain = _noise(rng, s, 16, 128)
    shade = 0.96 + 0.06 * (grain - 0.5)
    shade = np.where(f < 0.008, np.float32(0.55), np.where(f < 0.016, np.float32(1.1), shade))
    return shade * tint


_MAKERS = {
    "wood": _wood,
    "carpet": _carpet,
    "tiles": _tiles,
    "concrete": _concrete,
    "paint": _paint,
    "wallpaper": _wallpaper,
    "panels": _panels,
}


def make_texture(kind: str, color: Color, rng: np.random.Generator, size: int = TEXTURE_SIZE) -> np.ndarray:
    """A seamless sRGB uint8 (size, size, 3) texture of ``kind`` around the base colour ``color``.

    The pattern multiplies the base colour in linear light (converted back to sRGB through a table of
    1/1024 steps), so a flat pattern of value 1 would equal the flat colour. ``size`` must be a power of
    two of at least 256 (the noise grids divide it).
    """
    period(kind)
    if size < 256 or size & (size - 1):
        raise ValueError(f"texture size must be a power of two >= 256, got {size}")
    srgb = np.clip(np.asarray(color, dtype=np.float32), 0.0, 1.0)
    pattern = _MAKERS[kind](rng, size)
    # (pattern * linear base) ** (1 / 2.2) = pattern ** (1 / 2.2) * sRGB base, the power by table: one
    # uint8 table per channel (each level's power times the channel's base, rounded), looked up per texel
    q = np.clip(pattern * np.float32(_LEVELS), 0, 2 * _LEVELS - 1).astype(np.int32)
    lut = np.clip(np.rint(_root_table()[:, None] * (np.float32(255.0) * srgb)), 0, 255).astype(np.uint8)  # (levels, 3)
    if q.ndim == 2:
        return np.take(lut, q, axis=0)  # the same as lut[q], several times faster
    out = np.empty(q.shape, np.uint8)
    for c in range(3):
        out[..., c] = np.take(lut[:, c], q[..., c])
    return out


_LEVELS = 1024


def _root_table() -> np.ndarray:
    """x ** (1 / 2.2) at x = (k + 0.5) / _LEVELS, k < 2 * _LEVELS (patterns may exceed 1), float32."""
    global _ROOT
    if _ROOT is None:
        _ROOT = ((np.arange(2 * _LEVELS, dtype=np.float64) + 0.5) / _LEVELS) ** (1 / 2.2)
        _ROOT = _ROOT.astype(np.float32)
        _ROOT.setflags(write=False)
    return _ROOT


_ROOT: np.ndarray | None = None
