"""Visual parts: the meshes that the renderer draws.

Every body in the world (robot links, human limbs, floor objects) hands the
renderer a list of :class:`VisualPart`, each a mesh in its own local frame; the
body then supplies a 4x4 world pose per part each frame. Meshes are uploaded
once; only poses change between frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


def hsv_to_rgb(h: float, s: float, v: float) -> tuple[float, float, float]:
    """An HSV colour (each in [0, 1]) as sRGB."""
    i, f = int(h * 6) % 6, h * 6 - int(h * 6)
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    return [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]


@dataclass(frozen=True)
class VisualPart:
    """A rigid mesh, single-coloured or coloured per vertex.

    ``color`` is sRGB in [0, 1]; ``instance`` is the instance-mask group the part
    belongs to (a name from ``pointcog.types.INSTANCE_IDS`` or an object id).
    ``vertex_colors`` (V, 3) sRGB in [0, 1], where given, multiplies ``color``
    per vertex (skin tones, clothes patterns); it takes no part in equality.
    """

    name: str
    mesh: trimesh.Trimesh
    color: tuple[float, float, float]
    instance: str
    roughness: float = 0.8
    metallic: float = 0.0
    vertex_colors: np.ndarray | None = field(default=None, compare=False)
