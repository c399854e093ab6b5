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
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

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


def _sorted_mesh_nodes(self, scene):  # noqa: ANN001, ANN202  (replaces pyrender.Renderer._sorted_mesh_nodes)
    """Opaque meshes near to far, ties broken by node name.

    pyrender sorts far to near and breaks ties by set order, which changes from
    run to run; where two surfaces meet (z-fighting) the first drawn wins, so the
    order must be fixed for byte-identical frames. Near to far also lets the
    depth test skip hidden fragments early.
    """
    cam = scene.get_pose(scene.main_camera_node)[:3, 3]
    nodes = [n for n in scene.mesh_nodes if not n.mesh.is_transparent]
    trans = [n for n in scene.mesh_nodes if n.mesh.is_transparent]
    dist = {n: float(np.linalg.norm(scene.get_pose(n)[:3, 3] - cam)) for n in scene.mesh_nodes}
    nodes.sort(key=lambda n: (dist[n], n.name or ""))
    trans.sort(key=lambda n: (-dist[n], n.name or ""))
    return nodes + trans


def _install_msaa_switch() -> None:
    """Patch pyrender: framebuffers through ``_MSAA_SAMPLES`` (it hard-codes 4), deterministic draw order."""
    import pyrender.renderer as prr

    if getattr(prr.glRenderbufferStorageMultisample, "_pointcog", False):
        return
    prr.Renderer._sorted_mesh_nodes = _sorted_mesh_nodes
    original = prr.glRenderbufferStorageMultisample

    def storage(target, samples, internal_format, width, height):  # noqa: ANN001
        return original(target, _MSAA_SAMPLES, internal_format, width, height)

    storage._pointcog = True  # type: ignore[attr-defined]
    prr.glRenderbufferStorageMultisample = storage


SHADER_DIR = Path(__file__).resolve().parent / "shaders"


def _fast_shader_cache_class():  # -> type
    from pyrender.shader_program import ShaderProgramCache

    class FastShaderCache(ShaderProgramCache):
        """pyrender's shader cache with our cheaper ``mesh.frag`` for the forward pass."""

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):  # noqa: ANN001
            if fragment_shader == "mesh.frag":
                fragment_shader = str(SHADER_DIR / "mesh.frag")  # an absolute path wins in os.path.join
            return super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)

    return FastShaderCache


def _FastShaderCache():  # noqa: N802
    return _fast_shader_cache_class()()


_REFERENCE: dict[tuple[int, int], object] = {}


def reference_pyrender(width: int, height: int):  # -> pyrender.OffscreenRenderer
    """A stock pyrender renderer (4x MSAA, its own context): the "bare render" that bench compares with."""
    global _MSAA_SAMPLES
    import pyrender

    if (width, height) in _REFERENCE:
        return _REFERENCE[(width, height)]
    _install_msaa_switch()
    renderer = pyrender.OffscreenRenderer(width, height)
    _REFERENCE[(width, height)] = renderer  # never deleted: pyrender's delete terminates the shared EGL display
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
            offscreen = pyrender.OffscreenRenderer(width, height)
            offscreen._renderer._program_cache = _FastShaderCache()
            _OFFSCREEN[key] = offscreen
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
        # OpenCV puts pixel centres at integer coordinates and rows downwards; OpenGL samples
        # pixel centres at i + 0.5 with rows upwards. These principal points make pixel (u, v)
        # see exactly the ray (u - cx) / fx, (v - cy) / fy of the OpenCV model.
        self._camera = pyrender.IntrinsicsCamera(
            fx=intrinsics.fx, fy=intrinsics.fy, cx=intrinsics.cx + 0.5, cy=intrinsics.height - 0.5 - intrinsics.cy,
            znear=znear, zfar=zfar,
        )
        self._camera_node = self.scene.add(self._camera, pose=np.eye(4))
        sun = pyrender.DirectionalLight(color=np.ones(3), intensity=float(lighting.sun_intensity))
        self._sun, self._sun_pose = sun, lighting.sun_pose()
        self.scene.add(sun, pose=self._sun_pose)
        self._nodes: dict[str, object] = {}
        self._parts: dict[str, tuple[VisualPart, int]] = {}
        self._groups: dict[str, list[str]] = {}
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

    def add_merged(self, key: str, items: list[tuple[VisualPart, int, np.ndarray]], pose: np.ndarray | None = None) -> None:
        """Upload rigidly attached parts as few meshes: one per (instance id, material).

        ``items`` are (part, instance id, 4x4 pose of the part in the group frame).
        Each draw call costs about 0.2 ms of Python in pyrender, so a 48-part person
        drawn as 8 meshes saves several milliseconds a frame. Move the group with
        :meth:`set_group_pose`; replace it with :meth:`remove_group` + ``add_merged``.
        """
        if key in self._groups:
            raise ValueError(f"a group with key {key!r} is already in the renderer")
        merged: dict[tuple, list[trimesh.Trimesh]] = {}
        for part, instance_id, T in items:
            material = (instance_id, tuple(float(c) for c in part.color), float(part.roughness), float(part.metallic), part.instance)
            mesh = part.mesh.copy()
            mesh.apply_transform(np.asarray(T, dtype=np.float64))
            merged.setdefault(material, []).append(mesh)
        keys = []
        for j, ((instance_id, color, roughness, metallic, instance), meshes) in enumerate(sorted(merged.items(), key=lambda kv: kv[0][:4])):
            sub = f"{key}#{j}"
            mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
            self.add_part(sub, VisualPart(sub, mesh, color, instance, roughness, metallic), instance_id, pose)
            keys.append(sub)
        self._groups[key] = keys

    def set_group_pose(self, key: str, pose: np.ndarray) -> None:
        for sub in self._groups[key]:
            self.scene.set_pose(self._nodes[sub], pose)

    def remove_group(self, key: str) -> None:
        """Take a group out of the scene and free its GPU buffers."""
        for sub in self._groups.pop(key):
            node = self._nodes.pop(sub)
            part, _ = self._parts.pop(sub)
            self.triangles -= len(part.mesh.faces)
            self._free([node.mesh])
            self.scene.remove_node(node)

    def _free(self, meshes: list) -> None:
        """Delete meshes' GL buffers now (pyrender would only notice at the next render)."""
        platform = getattr(self._offscreen, "_platform", None)
        if platform is not None:
            platform.make_current()
        inner = getattr(self._offscreen, "_renderer", None)
        known = getattr(inner, "_meshes", None)
        for mesh in meshes:
            if known is not None and mesh in known:
                for primitive in mesh.primitives:
                    primitive.delete()
                known.discard(mesh)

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
        self._free(list(self.scene.meshes))
        self._nodes.clear()
        self._parts.clear()
        self._groups.clear()
        self.scene.clear()
