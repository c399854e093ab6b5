"""Visual parts: the meshes that the renderer draws.

Every body in the world (robot links, human limbs, floor objects) hands the
renderer a list of :class:`VisualPart`, each a mesh in its own local frame; the
body then supplies a 4x4 world pose per part each frame. Meshes are uploaded
once; only poses change between frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import trimesh


@dataclass(frozen=True)
class VisualPart:
    """A rigid, single-coloured mesh.

    ``color`` is sRGB in [0, 1]; ``instance`` is the instance-mask group the part
    belongs to (a name from ``pointcog.types.INSTANCE_IDS`` or an object id).
    """

    name: str
    mesh: trimesh.Trimesh
    color: tuple[float, float, float]
    instance: str
    roughness: float = 0.8
    metallic: float = 0.0
