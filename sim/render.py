"""Headless rendering of RGB, metric depth and instance masks with pyrender.

pyrender runs on EGL: Mesa's llvmpipe on a CPU machine, the GPU's driver where
there is one. ``PYOPENGL_PLATFORM`` must be set before OpenGL is first imported,
so import this module before anything else that imports OpenGL.

Meshes are uploaded once (:meth:`Renderer.add_part`); each frame only moves
nodes. One pass gives colour, metric depth and instance ids: multisampling is
off (pyrender's default 4x MSAA costs 2.5x the time on llvmpipe and would blend
ids at edges), and every part's instance id is written into the alpha channel
(opaque materials write their base-colour alpha untouched), so the mask is
exact and free. Ids therefore fit in 8 bits (0-255). One EGL context per image
size is shared by all renderers of a process (contexts are expensive and Mesa
does not always give their memory back); each renderer frees its own GPU
buffers on close.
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


_MSAA_SAMPLES = 0


def _install_msaa_switch() -> None:
    """Route pyrender's framebuffer allocation through ``_MSAA_SAMPLES`` (pyrender hard-codes 4)."""
    import pyrender.renderer as prr

    if getattr(prr.glRenderbufferStorageMultisample, "_pointcog", False):
        return
    original = prr.glRenderbufferStorageMultisample

    def storage(target, samples, internal_format, width, height):  # noqa: ANN001
        return original(target, _MSAA_SAMPLES, internal_format, width, height)

    storage._pointcog = True  # type: ignore[attr-defined]
    prr.glRenderbufferStorageMultisample = storage


def reference_pyrender(width: int, height: int):  # -> pyrender.OffscreenRenderer
    """A stock pyrender renderer (4x MSAA, its own context): the "bare render" that bench compares with."""
    global _MSAA_SAMPLES
    import pyrender

    _install_msaa_switch()
    renderer = pyrender.OffscreenRenderer(width, height)
    scene = pyrender.Scene()
    scene.add(pyrender.IntrinsicsCamera(1.0, 1.0, 0.0, 0.0))
    _MSAA_SAMPLES, saved = 4, _MSAA_SAMPLES
    try:
        renderer.render(scene)  # allocates its framebuffers now, with pyrender's 4 samples
    finally:
        _MSAA_SAMPLES = saved
    return renderer


class RendererError(RuntimeError):
    """Rendering could not start or failed; the message says what to install or change."""


_OFFSCREEN: dict[tuple[int, int], object] = {}


def _offscreen(width: int, height: int):  # -> pyrender.OffscreenRenderer
    key = (width, height)
    if key not in _OFFSCREEN:
        try:
            import pyrender

            _install_msaa_switch()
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
        self.scene = pyrender.Scene(bg_color=np.array([0.0, 0.0, 0.0, 0.0]), ambient_light=np.array([amb, amb, amb]))
        self._camera = pyrender.IntrinsicsCamera(
            fx=intrinsics.fx, fy=intrinsics.fy, cx=intrinsics.cx, cy=intrinsics.cy, znear=znear, zfar=zfar
        )
        self._camera_node = self.scene.add(self._camera, pose=np.eye(4))
        sun = pyrender.DirectionalLight(color=np.ones(3), intensity=float(lighting.sun_intensity))
        self._sun, self._sun_pose = sun, lighting.sun_pose()
        self.scene.add(sun, pose=self._sun_pose)
        self._nodes: dict[str, object] = {}
        self._parts: dict[str, tuple[VisualPart, int]] = {}
        self.triangles = 0
        self._closed = False

    def add_part(self, key: str, part: VisualPart, instance_id: int, pose: np.ndarray | None = None) -> None:
        """Upload one part's mesh under a unique ``key`` with its instance-mask id."""
        if key in self._nodes:
            raise ValueError(f"a part with key {key!r} is already in the renderer")
        if not 0 < instance_id < 256:
            raise ValueError(f"instance id {instance_id} of part {key!r} must be in 1..255 (it is stored in the alpha channel)")
        node = self.scene.add(self._mesh(key, part, instance_id), pose=np.eye(4) if pose is None else pose, name=key)
        self._nodes[key] = node
        self._parts[key] = (part, instance_id)
        self.triangles += len(part.mesh.faces)

    def _mesh(self, key: str, part: VisualPart, instance_id: int):  # -> pyrender.Mesh
        pr = self._pyrender
        rgb = np.clip(np.asarray(part.color, dtype=np.float64), 0.0, 1.0)
        material = pr.MetallicRoughnessMaterial(
            # sRGB -> linear (the shader re-applies gamma); alpha carries the instance id
            baseColorFactor=np.array([*(rgb ** 2.2), instance_id / 255.0]),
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
        return pr.Mesh([primitive], name=key)

    def copy_scene(self, T_world_camera: np.ndarray):  # -> pyrender.Scene
        """A new pyrender scene with fresh meshes in the current poses (a scene's meshes belong to one context)."""
        pr = self._pyrender
        scene = pr.Scene(bg_color=self.scene.bg_color, ambient_light=self.scene.ambient_light)
        for key, (part, instance_id) in self._parts.items():
            scene.add(self._mesh(key, part, instance_id), pose=self.scene.get_pose(self._nodes[key]))
        scene.add(self._camera, pose=np.asarray(T_world_camera, dtype=np.float64) @ CV_TO_GL)
        scene.add(self._sun, pose=self._sun_pose)
        return scene

    def set_pose(self, key: str, pose: np.ndarray) -> None:
        self.scene.set_pose(self._nodes[key], pose)

    def keys(self) -> list[str]:
        return list(self._nodes)

    def render(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One pass: sRGB colour (H,W,3 uint8), metric z-depth (H,W float32, 0 = nothing)
        and instance ids (H,W uint16, 0 = nothing) for a camera pose in the OpenCV optical frame."""
        self._check_open()
        self.scene.set_pose(self._camera_node, np.asarray(T_world_camera, dtype=np.float64) @ CV_TO_GL)
        try:
            rgba, depth = self._offscreen.render(self.scene, flags=self._pyrender.RenderFlags.RGBA)
        except Exception as exc:
            raise RendererError(f"pyrender failed to render ({type(exc).__name__}: {exc}); {EGL_HINT}") from exc
        ids = rgba[:, :, 3].astype(np.uint16)
        return np.ascontiguousarray(rgba[:, :, :3]), np.asarray(depth, dtype=np.float32), ids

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
        self._parts.clear()
        self.scene.clear()
