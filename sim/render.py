"""Headless rendering of RGB, metric depth and instance masks with pyrender.

pyrender runs on EGL: Mesa's llvmpipe on a CPU machine, the GPU's driver where
there is one. ``PYOPENGL_PLATFORM`` must be set before OpenGL is first imported,
so import this module before anything else that imports OpenGL.

Meshes are uploaded once (:meth:`Renderer.add_part`); each frame only moves
nodes. The colour/depth pass is multisampled (4x, as pyrender does); the
instance pass is a second, flat, non-multisampled pass, so ids never blend at
edges. One EGL context per image size is shared by all renderers of a process
(contexts are expensive and Mesa does not always give their memory back); each
renderer frees its own GPU buffers on close.
"""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402

from pointcog.types import Intrinsics  # noqa: E402
from sim.parts import VisualPart  # noqa: E402

EGL_HINT = (
    "headless rendering needs EGL: on Debian/Ubuntu run "
    "`apt-get update && apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri libgl1` "
    "(scripts/setup.sh does this), and keep PYOPENGL_PLATFORM=egl"
)

# OpenGL camera (looks down -z, y up) from the OpenCV optical frame (z forward, y down).
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


class RendererError(RuntimeError):
    """Rendering could not start or failed; the message says what to install or change."""


_OFFSCREEN: dict[tuple[int, int], object] = {}


def _offscreen(width: int, height: int):  # -> pyrender.OffscreenRenderer
    key = (width, height)
    if key not in _OFFSCREEN:
        try:
            import pyrender

            _OFFSCREEN[key] = pyrender.OffscreenRenderer(width, height)
        except Exception as exc:  # ImportError, EGL errors, GL errors
            raise RendererError(f"could not start an offscreen EGL renderer ({type(exc).__name__}: {exc}); {EGL_HINT}") from exc
    return _OFFSCREEN[key]


@dataclass(frozen=True)
class Lighting:
    """Ambient light and one sun (directional light), sRGB-ish intensities."""

    ambient: float = 0.35
    sun_intensity: float = 3.0
    sun_azimuth_deg: float = 30.0
    sun_elevation_deg: float = 60.0

    def sun_pose(self) -> np.ndarray:
        """World pose of a directional light shining along its -z towards the scene."""
        az, el = np.radians(self.sun_azimuth_deg), np.radians(self.sun_elevation_deg)
        towards_sun = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        z = towards_sun
        x = np.cross([0.0, 0.0, 1.0], z)
        if np.linalg.norm(x) < 1e-9:
            x = np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
        return T


class Renderer:
    """A pyrender scene plus the shared offscreen context that draws it."""

    def __init__(self, intrinsics: Intrinsics, lighting: Lighting = Lighting(), znear: float = 0.05, zfar: float = 30.0) -> None:
        import pyrender

        self._pyrender = pyrender
        self.intrinsics = intrinsics
        self._offscreen = _offscreen(intrinsics.width, intrinsics.height)
        amb = float(lighting.ambient)
        self.scene = pyrender.Scene(bg_color=np.array([0.0, 0.0, 0.0, 1.0]), ambient_light=np.array([amb, amb, amb]))
        self._camera = pyrender.IntrinsicsCamera(
            fx=intrinsics.fx, fy=intrinsics.fy, cx=intrinsics.cx, cy=intrinsics.cy, znear=znear, zfar=zfar
        )
        self._camera_node = self.scene.add(self._camera, pose=np.eye(4))
        sun = pyrender.DirectionalLight(color=np.ones(3), intensity=float(lighting.sun_intensity))
        self.scene.add(sun, pose=lighting.sun_pose())
        self._nodes: dict[str, object] = {}
        self._seg_colors: dict[object, np.ndarray] = {}
        self.triangles = 0
        self._closed = False

    def add_part(self, key: str, part: VisualPart, instance_id: int, pose: np.ndarray | None = None) -> None:
        """Upload one part's mesh under a unique ``key`` with its instance-mask id."""
        pr = self._pyrender
        if key in self._nodes:
            raise ValueError(f"a part with key {key!r} is already in the renderer")
        if not 0 <= instance_id < 65536:
            raise ValueError(f"instance id {instance_id} of part {key!r} does not fit a 16-bit mask")
        rgb = np.clip(np.asarray(part.color, dtype=np.float64), 0.0, 1.0)
        material = pr.MetallicRoughnessMaterial(
            baseColorFactor=np.array([*(rgb ** 2.2), 1.0]),  # sRGB -> linear; the shader re-applies gamma
            metallicFactor=float(part.metallic),
            roughnessFactor=float(part.roughness),
            alphaMode="OPAQUE",
        )
        mesh = part.mesh
        primitive = pr.Primitive(
            positions=np.asarray(mesh.vertices, dtype=np.float32),
            normals=np.asarray(mesh.vertex_normals, dtype=np.float32),
            indices=np.asarray(mesh.faces, dtype=np.uint32),
            material=material,
            mode=pr.constants.GLTF.TRIANGLES,
        )
        node = self.scene.add(pr.Mesh([primitive], name=key), pose=np.eye(4) if pose is None else pose, name=key)
        self._nodes[key] = node
        self._seg_colors[node] = np.array([instance_id & 255, instance_id >> 8, 0], dtype=np.uint8)
        self.triangles += len(mesh.faces)

    def set_pose(self, key: str, pose: np.ndarray) -> None:
        self.scene.set_pose(self._nodes[key], pose)

    def keys(self) -> list[str]:
        return list(self._nodes)

    def _place_camera(self, T_world_camera: np.ndarray) -> None:
        self.scene.set_pose(self._camera_node, np.asarray(T_world_camera, dtype=np.float64) @ CV_TO_GL)

    def render_color_depth(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shaded sRGB image (H,W,3 uint8) and metric z-depth (H,W float32, 0 = nothing)."""
        self._check_open()
        self._place_camera(T_world_camera)
        try:
            color, depth = self._offscreen.render(self.scene)
        except Exception as exc:
            raise RendererError(f"pyrender failed to render ({type(exc).__name__}: {exc}); {EGL_HINT}") from exc
        return np.ascontiguousarray(color[:, :, :3]), np.asarray(depth, dtype=np.float32)

    def render_instances(self, T_world_camera: np.ndarray) -> np.ndarray:
        """Instance ids (H,W uint16) from a flat, non-multisampled pass; 0 where nothing was drawn."""
        self._check_open()
        self._place_camera(T_world_camera)
        flags = self._pyrender.RenderFlags.SEG
        seg, _ = self._offscreen.render(self.scene, flags=flags, seg_node_map=self._seg_colors)
        return seg[:, :, 0].astype(np.uint16) | (seg[:, :, 1].astype(np.uint16) << 8)

    def render(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Colour, depth and instance mask for one camera pose (OpenCV optical frame)."""
        color, depth = self.render_color_depth(T_world_camera)
        return color, depth, self.render_instances(T_world_camera)

    def _check_open(self) -> None:
        if self._closed:
            raise RendererError("this Renderer is closed")

    def close(self) -> None:
        """Free this scene's GPU buffers (the shared EGL context stays); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        platform = getattr(self._offscreen, "_platform", None)
        if platform is not None:
            platform.make_current()
        inner = getattr(self._offscreen, "_renderer", None)
        known = getattr(inner, "_meshes", None)
        for mesh in list(self.scene.meshes):
            if known is not None and mesh in known:
                for primitive in mesh.primitives:
                    primitive.delete()
                known.discard(mesh)
        self._nodes.clear()
        self._seg_colors.clear()
        self.scene.clear()
