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
buffers on close. The forward pass leaves out meshes wholly outside the view and pyrender's repeated
uniform calls whose value a program already holds; neither changes a pixel.

Optional looks, all off by default (a scene without them renders the bytes it always did, because the
shader code they add is compiled only where its define is set): base-colour textures with UVs
(:meth:`Renderer.add_part` ``uv``/``texture``), a solid-noise material variation (``variation``), point
and spot lights (:meth:`Renderer.add_light`) and the sun's shadow (``Lighting.shadows``): a depth map of
the shadow casters (the person and the objects, not the room or the moving robot) seen from the sun,
fitted tightly around them and redrawn only when a caster changes, never per frame.
"""

from __future__ import annotations

import os
import sys
import types

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import itertools  # noqa: E402
import math  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from pointcog.types import Intrinsics  # noqa: E402
from sim.errors import SimError  # noqa: E402
from sim.resources import resource_path  # noqa: E402
from sim.world.parts import VisualPart  # noqa: E402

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


SHADER_DIR = resource_path("shaders")


def _fast_shader_cache_class():  # -> type
    from pyrender.shader_program import ShaderProgramCache

    class FastShaderCache(ShaderProgramCache):
        """pyrender's shader cache with our cheaper ``mesh.frag`` for the forward pass; ``extra`` holds
        defines the current :class:`Renderer` adds to it (``POINTCOG_LAMPS`` where it has lamps)."""

        extra: dict[str, int] = {}

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):  # noqa: ANN001
            if fragment_shader == "mesh.frag":
                fragment_shader = str(SHADER_DIR / "mesh.frag")  # an absolute path wins in os.path.join
                if self.extra:
                    defines = {**(defines or {}), **self.extra}
            program = super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)
            if "set_uniform" not in vars(program):
                program.set_uniform = types.MethodType(_cached_set_uniform, program)
            return program

    return FastShaderCache


def _FastShaderCache():  # noqa: N802
    return _fast_shader_cache_class()()


def _uniform_value(value, unsigned: bool):  # noqa: ANN001, ANN202
    """(GL function, its arguments after the location) for a uniform value, as pyrender's
    ``ShaderProgram.set_uniform`` chooses them (its dtype conversions and function table included)."""
    import pyrender.shader_program as psp

    if isinstance(value, np.ndarray):
        if value.ndim == 1:
            if np.issubdtype(value.dtype, np.unsignedinteger) or unsigned:
                code, value = "u", value.astype(np.uint32)
            elif np.issubdtype(value.dtype, np.integer):
                code, value = "i", value.astype(np.int32)
            else:
                code, value = "f", value.astype(np.float32)
            return psp.ShaderProgram._FUNC_MAP[(value.shape[0], code)], (1, value)
        return psp.ShaderProgram._FUNC_MAP[(value.shape[0], value.shape[1])], (1, psp.GL_TRUE, value)
    if isinstance(value, float):
        return psp.glUniform1f, (value,)
    if isinstance(value, int):
        return (psp.glUniform1ui if unsigned else psp.glUniform1i), (value,)
    raise ValueError("Invalid data type")


def _cached_set_uniform(self, name: str, value, unsigned: bool = False) -> None:  # noqa: ANN001
    """pyrender's ``ShaderProgram.set_uniform`` (the same GL call with the same value; errors and unknown
    names ignored, as there), with each name's location looked up once per linked program and the call
    left out where the uniform already holds that value: a program keeps its uniforms, and pyrender sets
    the same camera, light and material values again for every draw (about 300 calls a frame)."""
    import pyrender.shader_program as psp

    cache: tuple[int, dict[str, int], dict[int, tuple]] | None = getattr(self, "_pointcog_uniforms", None)
    if cache is None or cache[0] != self._program_id:
        cache = (self._program_id, {}, {})
        self._pointcog_uniforms = cache
    program_id, locations, held = cache
    try:
        loc = locations.get(name)
        if loc is None:
            loc = locations[name] = psp.glGetUniformLocation(program_id, name)
        if loc == -1:
            return
        key: tuple
        if isinstance(value, np.ndarray):
            key = (value.dtype.str, value.shape, value.tobytes(), unsigned)
        else:
            key = (type(value), value, unsigned)
        if held.get(loc) == key:
            return
        function, args = _uniform_value(value, unsigned)
        function(loc, *args)
        held[loc] = key
    except Exception:  # noqa: BLE001  (pyrender's set_uniform ignores every failure too)
        return


_REFERENCE: dict[tuple[int, int], object] = {}
#: The process that made this module's EGL contexts (a forked child inherits them, unusable).
_GL_PID: int | None = None


def _check_not_forked() -> None:
    """RendererError in a process forked from one that had rendered: its EGL context does not survive fork
    (a render there blocks in glReadPixels forever), so say how to start such workers instead."""
    global _GL_PID
    if _GL_PID is not None and _GL_PID != os.getpid():
        raise RendererError(
            f"this process (pid {os.getpid()}) was forked from one that had already rendered (pid {_GL_PID}); an EGL "
            "context does not survive fork, so start worker processes with the 'spawn' or 'forkserver' method, e.g. "
            "gymnasium.vector.AsyncVectorEnv(fns, context='spawn'), or make them before the parent renders"
        )
    _GL_PID = os.getpid()


def reference_pyrender(width: int, height: int):  # -> pyrender.OffscreenRenderer
    """A stock pyrender renderer (4x MSAA, its own context): the "bare render" that bench compares with."""
    global _MSAA_SAMPLES
    import pyrender

    _check_not_forked()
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


def _unit_rows(x: np.ndarray) -> np.ndarray:
    """(3, m) vectors (one per column) scaled to unit length, zero where not longer than ``_UNIT_EPS``."""
    length = np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    long = length > _UNIT_EPS
    if long.all():  # the usual case: no zero-length edge (the mask's multiply by 1.0 is exact)
        return x / length
    return x / np.where(long, length, 1.0) * long


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted vertex normals, as trimesh's ``Trimesh.vertex_normals`` computes them
    (degenerate faces skipped, zero-angle faces weighted 1 where a vertex has no other weight,
    unreferenced vertices zero), with ``np.bincount`` instead of a sparse matrix and
    trimesh's cache checks: about 10x faster on the small meshes of a scene. The per-face work runs on
    (3, faces) coordinate rows (contiguous, a third of the temporaries' strides), each sum of three
    products written out in trimesh's order, so the bytes are those of the (faces, 3) arithmetic."""
    v = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    n = len(v)
    if len(faces) == 0:
        return np.zeros((n, 3))
    corners = np.ascontiguousarray(v.T)[:, faces.T]  # (xyz, corner, face)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    e, g = b - a, c - a
    cross = np.empty_like(e)
    cross[0] = e[1] * g[2] - e[2] * g[1]
    cross[1] = e[2] * g[0] - e[0] * g[2]
    cross[2] = e[0] * g[1] - e[1] * g[0]
    norm = np.sqrt(cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2])
    ok = norm > _UNIT_EPS  # trimesh.util.unitize's validity threshold
    fn = cross / np.where(ok, norm, 1.0)
    u, w, t = _unit_rows(e), _unit_rows(g), _unit_rows(c - b)
    ang = np.empty((3, len(faces)))
    ang[0] = np.arccos(np.clip(u[0] * w[0] + u[1] * w[1] + u[2] * w[2], -1, 1))
    ang[1] = np.arccos(np.clip(-u[0] * t[0] + -u[1] * t[1] + -u[2] * t[2], -1, 1))
    ang[2] = np.pi - ang[0] - ang[1]
    ang[:, (ang < _MERGE_TOL).any(axis=0)] = 0.0
    ang = np.ascontiguousarray(ang.T)  # (face, corner): the order of faces.ravel(), which the sums follow
    if not ok.all():
        faces, fn, ang = faces[ok], fn[:, ok], ang[ok]
    flat = faces.ravel()
    if not ang.all():
        weight = np.bincount(flat, weights=ang.ravel(), minlength=n)
        ang = np.where(weight[faces] > 0.0, ang, 1.0)
    summed = np.empty((3, n))
    for k in range(3):
        summed[k] = np.bincount(flat, weights=(ang * fn[k][:, None]).ravel(), minlength=n)
    length = np.sqrt(summed[0] * summed[0] + summed[1] * summed[1] + summed[2] * summed[2])
    good = length > _UNIT_EPS
    return np.ascontiguousarray(np.where(good, summed / np.where(good, length, 1.0), 0.0).T)


def _rgbx(texture: np.ndarray) -> np.ndarray:
    """An sRGB (H, W, 3) uint8 texture as (H, W, 4) with alpha 255: uploaded without the driver's RGB ->
    RGBA repacking, sampled to the same rgb (mesh.frag reads only rgb; opaque, so never transparent)."""
    return cv2.cvtColor(np.ascontiguousarray(texture), cv2.COLOR_RGB2RGBA)  # alpha 255 (25x numpy's strided copy)


_MIP_MASK = np.uint32(0xFEFEFEFE)


def _average_texels(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Each byte of two arrays of packed RGBA texels (uint32) averaged, rounding half up: (p | q) minus
    half of (p ^ q), its bits kept within their bytes by the mask (so no carry crosses a channel)."""
    r = np.bitwise_xor(p, q)
    r &= _MIP_MASK
    r >>= 1
    return np.subtract(p | q, r, out=r)


def mipmap_chain(rgba: np.ndarray) -> list[np.ndarray]:
    """Levels 1, 2, ... (down to 1x1) of an (H, W, 4) uint8 image whose sides are powers of two, as
    llvmpipe's ``glGenerateMipmap`` makes them, bit for bit: each level from the one above, texel pairs
    along rows averaged first, then pairs of rows (each rounding half up). About 0.5 ms for 512x512."""
    h, w = rgba.shape[:2]
    level = np.ascontiguousarray(rgba).view(np.uint32).reshape(h, w)
    levels = []
    while level.shape[0] > 1 or level.shape[1] > 1:
        if level.shape[1] > 1:
            level = _average_texels(level[:, 0::2], level[:, 1::2])
        if level.shape[0] > 1:
            level = _average_texels(level[0::2], level[1::2])
        levels.append(level.view(np.uint8).reshape(*level.shape, 4))
    return levels


def _power_of_two(n: int) -> bool:
    return n > 0 and n & (n - 1) == 0


_LLVMPIPE: dict[int, bool] = {}  # {pid: whether this process's GL renderer is llvmpipe}


def _cpu_mipmaps() -> bool:
    """Whether textures get their mipmaps from :func:`mipmap_chain` (the current context is llvmpipe's,
    whose ``glGenerateMipmap`` it reproduces; its first call compiles a blit shader, ~100 ms a process)."""
    pid = os.getpid()
    if pid not in _LLVMPIPE:
        from OpenGL.GL import GL_RENDERER, glGetString

        _LLVMPIPE[pid] = b"llvmpipe" in (glGetString(GL_RENDERER) or b"")
    return _LLVMPIPE[pid]


def _add_texture_to_context(self) -> None:  # noqa: ANN001  (a pyrender.Texture method)
    """pyrender's ``Texture._add_to_context`` for an RGBA uint8 texture with power-of-two sides on
    llvmpipe, with the mipmap levels from :func:`mipmap_chain` uploaded in place of ``glGenerateMipmap``
    (the same texels, so the same frames); every other texture takes pyrender's own path."""
    import pyrender.texture as prt

    source = self.source
    if (
        source is None
        or self.source_channels != "RGBA"
        or source.dtype != np.uint8
        or self.data_format != prt.GL_UNSIGNED_BYTE
        or source.ndim != 3
        or not (_power_of_two(source.shape[0]) and _power_of_two(source.shape[1]))
        or self.sampler.minFilter is not None
        or self.sampler.magFilter is not None
        or not _cpu_mipmaps()
    ):
        return prt.Texture._add_to_context(self)
    if self._texid is not None:
        raise ValueError("Texture already loaded into OpenGL context")
    self._texid = prt.glGenTextures(1)
    prt.glBindTexture(self.tex_type, self._texid)
    data = np.ascontiguousarray(source[::-1])  # rows flipped for OpenGL, as pyrender uploads them
    for i, level in enumerate([data, *mipmap_chain(data)]):
        prt.glTexImage2D(self.tex_type, i, prt.GL_RGBA, level.shape[1], level.shape[0], 0, prt.GL_RGBA, self.data_format, level)
    prt.glTexParameteri(self.tex_type, prt.GL_TEXTURE_MAG_FILTER, prt.GL_LINEAR)
    prt.glTexParameteri(self.tex_type, prt.GL_TEXTURE_MIN_FILTER, prt.GL_LINEAR_MIPMAP_LINEAR)
    prt.glTexParameteri(self.tex_type, prt.GL_TEXTURE_WRAP_S, self.sampler.wrapS)
    prt.glTexParameteri(self.tex_type, prt.GL_TEXTURE_WRAP_T, self.sampler.wrapT)
    prt.glTexParameterfv(self.tex_type, prt.GL_TEXTURE_BORDER_COLOR, 255 * np.ones(4).astype(np.uint8))
    prt.glBindTexture(self.tex_type, 0)


def _holds_vertex_normals(mesh: trimesh.Trimesh) -> bool:
    """``"vertex_normals" in mesh._cache``, without hashing the mesh's arrays (trimesh's cache check) when
    the cache has no normals at all (the usual case): its check can only drop entries, never add one."""
    return "vertex_normals" in mesh._cache.cache and "vertex_normals" in mesh._cache


def mesh_vertex_normals(mesh: trimesh.Trimesh) -> np.ndarray:
    """A mesh's own vertex normals where it holds some (loaded or set), else :func:`vertex_normals`."""
    if _holds_vertex_normals(mesh):
        return np.asarray(mesh.vertex_normals, dtype=np.float64)
    return vertex_normals(mesh.vertices, mesh.faces)


_UNIT_EPS = 1e-13  # trimesh.util.TOL_ZERO
_MERGE_TOL = 1e-8


def _moved_arrays(mesh: trimesh.Trimesh, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(vertices, faces, vertex normals or None) of ``mesh`` moved by the 4x4 ``T``, as
    ``mesh.copy().apply_transform(T)`` gives them (faces reversed by a reflection). The normals are
    None unless the mesh holds its own (then moved through the adjugate, as trimesh does): the
    caller computes them on the moved, merged arrays, as trimesh would on the merged mesh."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64) if _holds_vertex_normals(mesh) else None
    if np.array_equal(T, _EYE4):
        return vertices, faces, normals
    M = T[:3, :3]
    vertices = vertices @ M.T + T[:3, 3]
    det = float(np.linalg.det(M))
    if normals is not None:
        normals = normals @ (det * np.linalg.inv(M))
        length = np.sqrt((normals * normals).sum(axis=1))
        normals = normals / np.where(length > 0, length, 1.0)[:, None]
    if det < 0:
        faces = faces[:, ::-1]
    return vertices, faces, normals


_EYE4 = np.eye(4)
_EYE4.setflags(write=False)
#: Merged arrays of groups made of shared meshes (the robot's, built once per process): keyed by the
#: meshes' identities (the entries hold the meshes, so an id cannot be reused) and the poses' bytes.
_MERGED: dict[tuple, tuple[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}


def _shared_mesh_ids() -> frozenset[int]:
    robot = sys.modules.get("sim.world.robot")  # not loaded: there are no robot meshes (and no import here)
    if robot is None:
        return frozenset()
    meshes = robot._cached_meshes()
    if _SHARED[0] is not meshes:
        _SHARED[:] = [meshes, frozenset(id(m) for m in meshes)]
    return _SHARED[1]


_SHARED: list = [None, frozenset()]


def _merged_arrays(members: list[tuple[trimesh.Trimesh, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, vertex normals) of meshes moved by their poses and merged, as :meth:`Renderer.add_merged`
    uploads them. A group of the robot's meshes (built once per process and shared read-only by every
    scene, ``sim.world.robot._cached_meshes``) keeps its result for the next scene (read-only arrays):
    merging them and their normals is 3-5 ms a scene."""
    shared = all(id(m) in _shared_mesh_ids() for m, _ in members)
    if shared:
        key = tuple((id(m), T.tobytes()) for m, T in members)
        hit = _MERGED.get(key)
        if hit is not None:
            return hit[1]
    arrays = [_moved_arrays(m, T) for m, T in members]
    offsets = np.cumsum([0] + [len(v) for v, _, _ in arrays[:-1]])
    vertices = np.concatenate([v for v, _, _ in arrays])
    faces = np.concatenate([f + o for (_, f, _), o in zip(arrays, offsets)])
    if all(n is None for _, _, n in arrays):  # no shared vertices between parts: one call for all
        normals = vertex_normals(vertices, faces)
    else:
        normals = np.concatenate([vertex_normals(v, f) if n is None else n for v, f, n in arrays])
    if shared:
        for a in (vertices, faces, normals):
            a.setflags(write=False)
        if len(_MERGED) >= 16:
            _MERGED.clear()
        _MERGED[key] = (tuple(m for m, _ in members), (vertices, faces, normals))
    return vertices, faces, normals


_NODE_POSES: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _node(pr, name: str, mesh, pose: np.ndarray):  # noqa: ANN001, ANN202  -> pyrender.Node
    """``pyrender.Node(name=name, matrix=pose, mesh=mesh)`` in the same state (rotation, scale and
    translation decomposed from ``pose``, matrix rebuilt from them on use), with the decomposition
    (an eigen-solve, ~0.5 ms) kept for poses seen before, such as the identity."""
    pose = np.asarray(pose, dtype=np.float64)
    key = pose.tobytes()
    trs = _NODE_POSES.get(key)
    if trs is None:
        probe = pr.Node(matrix=pose.copy())
        trs = (probe.rotation, probe.scale, probe.translation)
        for a in trs:
            a.setflags(write=False)
        if len(_NODE_POSES) > 256:
            _NODE_POSES.clear()
        _NODE_POSES[key] = trs
    node = pr.Node(name=name, mesh=mesh)
    node._rotation, node._scale, node._translation = trs
    node._matrix = None
    return node


def split_rgba(rgba: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(contiguous RGB uint8, alpha as uint16) of an (H, W, 4) uint8 image. The read-back frame is a
    row-flipped view of GL's buffer: OpenCV's channel drop and flip on the buffer itself are ~5x faster
    than numpy's strided copy of the view, with the same bytes."""
    base = rgba[::-1]
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] != 4 or not base.flags.c_contiguous:
        return np.ascontiguousarray(rgba[:, :, :3]), rgba[:, :, 3].astype(np.uint16)
    rgb = cv2.flip(cv2.cvtColor(base, cv2.COLOR_RGBA2RGB), 0)
    ids = cv2.flip(cv2.extractChannel(base, 3), 0).astype(np.uint16)
    return rgb, ids


class RendererError(SimError, RuntimeError):
    """Rendering could not start or failed; the message says what to install or change."""


_OFFSCREEN: dict[tuple[int, int], object] = {}


def _read_single_sample_framebuffer(self, scene, flags):  # noqa: ANN001, ANN202  (a pyrender.Renderer method)
    """pyrender's ``_read_main_framebuffer`` for our single-sample pass, with the same results.

    With 0 samples the "multisample" buffers the pass draws into are plain ones, so they are read
    directly (pyrender first blits them into a second pair: two full-frame copies); depth is
    linearised with pyrender's float32 arithmetic on the whole image (it gathers and scatters the
    finite pixels through boolean indexing), far-plane pixels set to 0 afterwards. 8-12 ms a frame less.
    """
    import pyrender.renderer as prr

    if _MSAA_SAMPLES != 0 or flags & prr.RenderFlags.DEPTH_ONLY or not flags & prr.RenderFlags.RGBA or sys.platform == "darwin":
        return prr.Renderer._read_main_framebuffer(self, scene, flags)
    width, height = self._main_fb_dims[0], self._main_fb_dims[1]
    prr.glBindFramebuffer(prr.GL_READ_FRAMEBUFFER, self._main_fb_ms)
    raw = np.frombuffer(prr.glReadPixels(0, 0, width, height, prr.GL_DEPTH_COMPONENT, prr.GL_FLOAT), dtype=np.float32)
    raw = raw.reshape((height, width))[::-1]
    far = raw == 1.0
    depth = 2.0 * raw - 1.0  # float32, as pyrender computes it
    z_near = scene.main_camera_node.camera.znear
    z_far = scene.main_camera_node.camera.zfar
    if z_far is None:
        np.subtract(1.0, depth, out=depth)
        np.divide(2 * z_near, depth, out=depth)
    else:
        np.multiply(depth, z_far - z_near, out=depth)
        np.subtract(z_far + z_near, depth, out=depth)
        np.divide(2.0 * z_near * z_far, depth, out=depth)
    depth[far] = 0.0
    color = np.frombuffer(prr.glReadPixels(0, 0, width, height, prr.GL_RGBA, prr.GL_UNSIGNED_BYTE), dtype=np.uint8)
    return color.reshape((height, width, 4))[::-1], depth


def _offscreen(width: int, height: int):  # -> pyrender.OffscreenRenderer
    key = (width, height)
    _check_not_forked()
    if key not in _OFFSCREEN:
        try:
            import pyrender

            _install_msaa_switch()
            offscreen = pyrender.OffscreenRenderer(width, height)
            offscreen._renderer._program_cache = _FastShaderCache()
            offscreen._renderer._read_main_framebuffer = types.MethodType(_read_single_sample_framebuffer, offscreen._renderer)
            _install_shadow_cache(offscreen._renderer)
            _install_culling(offscreen._renderer)
            _install_light_order(offscreen._renderer)
            _install_program_memo(offscreen._renderer)
            _OFFSCREEN[key] = offscreen
        except Exception as exc:  # ImportError, EGL errors, GL errors
            raise RendererError(f"could not start an offscreen EGL renderer ({type(exc).__name__}: {exc}); {EGL_HINT}") from exc
    return _OFFSCREEN[key]


def _outside_view(corners: np.ndarray, PV: np.ndarray, pose: np.ndarray) -> bool:
    """Whether a box (its 8 corners, homogeneous (8, 4)) moved by ``pose`` lies wholly outside one
    plane of the clip volume of ``PV``: then every triangle inside it is clipped away whole, and leaving
    its draw out changes no pixel. The margin (1e-4 of the clip coordinates) covers the GPU's float32
    transform, so a box that only grazes a plane is drawn."""
    c = corners @ (PV @ pose).T
    w = c[:, 3:4]
    planes = np.concatenate([w + c[:, :3], w - c[:, :3]], axis=1)  # >= 0 inside, per plane
    tol = 1e-4 * (np.abs(c).max() + 1.0)
    return bool((planes < -tol).all(axis=0).any())


def _box_corners(mesh) -> np.ndarray:  # noqa: ANN001  (a pyrender.Mesh)
    """(8, 4) homogeneous corners of the box around a mesh's vertex positions (model frame)."""
    positions = np.concatenate([np.asarray(p.positions, dtype=np.float64).reshape(-1, 3) for p in mesh.primitives])
    if len(positions) == 0:  # nothing to draw: a box that no plane excludes, so the draw stays as it was
        return np.zeros((8, 4))
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    return np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


class _NamedLightOrder:
    """A pyrender scene whose ``light_nodes`` come in name order (pyrender's is a set's, which changes from
    run to run: with two lamps of one kind their shader slots, and so the order of the float sums, and
    so a few pixels' last bit, changed between processes)."""

    def __init__(self, scene) -> None:  # noqa: ANN001
        self._scene = scene
        self.light_nodes = sorted(scene.light_nodes, key=lambda n: n.name or "")

    def __getattr__(self, name: str):  # noqa: ANN204
        return getattr(self._scene, name)


def _install_light_order(inner) -> None:  # noqa: ANN001  (a pyrender.Renderer)
    """Bind the lights to their shader slots in name order (see :class:`_NamedLightOrder`)."""
    original = inner._bind_lighting

    def bind_lighting(scene, program, node, flags):  # noqa: ANN001, ANN202
        return original(_NamedLightOrder(scene), program, node, flags)

    inner._bind_lighting = bind_lighting


def _install_pose_cache(scene) -> None:  # noqa: ANN001  (a pyrender.Scene)
    """Keep ``scene.get_pose``'s answer for a node hung directly from the world until its matrix is
    replaced (``set_pose`` or a TRS setter gives the node a new matrix object): pyrender asks for the
    same poses ~80 times a frame (each a graph-path lookup and a matrix product). Returns copies."""
    original_get, original_set, original_remove, original_clear = (scene.get_pose, scene.set_pose, scene.remove_node, scene.clear)
    poses: dict[object, tuple[object, np.ndarray]] = {}

    def get_pose(node):  # noqa: ANN001, ANN202
        hit = poses.get(node)
        if hit is not None and hit[0] is node._matrix and node in scene.nodes:
            return hit[1].copy()
        pose = original_get(node)
        if len(scene._path_cache.get(node, ())) == 2 and node._matrix is not None:
            if len(poses) > 4096:
                poses.clear()
            poses[node] = (node._matrix, pose.copy())
        return pose

    def set_pose(node, pose):  # noqa: ANN001, ANN202
        poses.pop(node, None)
        return original_set(node, pose)

    def remove_node(node):  # noqa: ANN001, ANN202
        poses.clear()  # the node and any below it
        return original_remove(node)

    def clear():  # noqa: ANN202
        poses.clear()
        return original_clear()

    scene.get_pose, scene.set_pose, scene.remove_node, scene.clear = get_pose, set_pose, remove_node, clear


def _install_program_memo(inner) -> None:  # noqa: ANN001  (a pyrender.Renderer)
    """Keep each primitive's shader program (and the light limits, a GL query) instead of rebuilding its
    defines and cache key for every draw: the same program pyrender would pick, while it stays linked."""
    original_program = inner._get_primitive_program
    original_limits = inner._compute_max_n_lights
    limits: dict[int, list[int]] = {}

    def max_n_lights(flags):  # noqa: ANN001, ANN202
        hit = limits.get(int(flags))
        if hit is None:
            hit = limits[int(flags)] = original_limits(flags)
        return list(hit)

    def primitive_program(primitive, flags, program_flags):  # noqa: ANN001, ANN202
        extra = getattr(inner._program_cache, "extra", None) or {}
        key = (int(flags), int(program_flags), tuple(sorted(extra.items())))
        memo = getattr(primitive, "_pointcog_programs", None)
        if memo is None:
            memo = primitive._pointcog_programs = {}
        program = memo.get(key)
        if program is None or not program._in_context():
            program = memo[key] = original_program(primitive, flags, program_flags)
        return program

    inner._compute_max_n_lights = max_n_lights
    inner._get_primitive_program = primitive_program


def _install_culling(inner) -> None:  # noqa: ANN001  (a pyrender.Renderer)
    """Leave out of the forward pass the meshes whose bounding box is outside the camera's view (the
    robot's own body below the Kinect, objects behind it): each draw costs pyrender ~0.4 ms of Python
    and llvmpipe its vertex work, and such a draw gives no fragment. The shadow pass draws all casters."""
    original_pass = inner._forward_pass
    state = {"on": False}

    def box(mesh) -> np.ndarray:  # noqa: ANN001
        corners = getattr(mesh, "_pointcog_corners", None)  # kept on the mesh: its vertices never change
        if corners is None:
            corners = mesh._pointcog_corners = _box_corners(mesh)
        return corners

    def sorted_nodes(scene):  # noqa: ANN001, ANN202
        nodes = _sorted_mesh_nodes(inner, scene)
        if not state["on"] or any(p.poses is not None for n in nodes for p in n.mesh.primitives):
            return nodes  # instanced primitives reach beyond their mesh's bounds
        V, P = inner._get_camera_matrices(scene)
        PV = P @ V
        return [n for n in nodes if not _outside_view(box(n.mesh), PV, scene.get_pose(n))]

    def forward_pass(scene, flags, seg_node_map=None):  # noqa: ANN001, ANN202
        state["on"] = True
        try:
            return original_pass(scene, flags, seg_node_map=seg_node_map)
        finally:
            state["on"] = False

    inner._sorted_mesh_nodes = sorted_nodes
    inner._forward_pass = forward_pass


SHADOW_MAP_SIZE = 1024  # texels per side of the sun's shadow map
SHADOW_DEPTH_M = 40.0  # depth range of the shadow map (the shader's bias, 0.0005, is 2 cm of it)
#: Groups that neither cast shadows nor invalidate the shadow map: the room (it receives them; its
#: ceiling would shade everything) and the robot (it moves every frame; its own shadow is left out).
NON_CASTERS = ("room", "robot")


def _install_shadow_cache(inner) -> None:  # noqa: ANN001  (a pyrender.Renderer)
    """Let a light carry its own shadow camera and draw its map only when out of date.

    A light with a ``_pointcog_shadow`` = (V, P, token, caster node names) attribute gets that light
    camera (instead of pyrender's whole-scene fit) and a shadow pass that draws only the casters, at the
    map's own size, and is skipped while the map already holds ``token``'s casters. A map that pyrender
    (re)uploads, as it does when another scene was drawn in between, is out of date again. Lights
    without the attribute keep pyrender's behaviour.
    """
    import pyrender.renderer as prr
    from OpenGL.GL import GL_CLAMP_TO_BORDER, GL_COMPARE_REF_TO_TEXTURE, GL_TEXTURE_COMPARE_FUNC, GL_TEXTURE_COMPARE_MODE

    fresh: dict[object, object] = {}
    original_update = inner._update_context
    original_pass = inner._shadow_mapping_pass
    original_matrices = inner._get_light_cam_matrices

    def update_context(scene, flags):  # noqa: ANN001, ANN202
        before = set(inner._shadow_textures)
        original_update(scene, flags)
        after = inner._shadow_textures
        for t in before ^ after:
            fresh.pop(t, None)

    def light_matrices(scene, light_node, flags):  # noqa: ANN001, ANN202
        info = getattr(light_node.light, "_pointcog_shadow", None)
        return original_matrices(scene, light_node, flags) if info is None else (info[0], info[1])

    def shadow_pass(scene, light_node, flags):  # noqa: ANN001, ANN202
        light = light_node.light
        info = getattr(light, "_pointcog_shadow", None)
        if info is None:
            return original_pass(scene, light_node, flags)
        V, P, token, casters = info
        tex = light.shadow_texture
        if fresh.get(tex) == token:
            return None
        inner._configure_shadow_framebuffer()
        prr.glBindFramebuffer(prr.GL_FRAMEBUFFER, inner._shadow_fb)
        tex._bind()
        tex._bind_as_depth_attachment()
        prr.glActiveTexture(prr.GL_TEXTURE0)
        tex._bind()
        prr.glDrawBuffer(prr.GL_NONE)
        prr.glReadBuffer(prr.GL_NONE)
        # sampled with a hardware depth compare, bilinearly filtered (sampler2DShadow in mesh.frag)
        prr.glTexParameteri(prr.GL_TEXTURE_2D, prr.GL_TEXTURE_MIN_FILTER, prr.GL_LINEAR)
        prr.glTexParameteri(prr.GL_TEXTURE_2D, prr.GL_TEXTURE_MAG_FILTER, prr.GL_LINEAR)
        prr.glTexParameteri(prr.GL_TEXTURE_2D, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE)
        prr.glTexParameteri(prr.GL_TEXTURE_2D, GL_TEXTURE_COMPARE_FUNC, prr.GL_LEQUAL)
        prr.glTexParameteri(prr.GL_TEXTURE_2D, prr.GL_TEXTURE_WRAP_S, GL_CLAMP_TO_BORDER)  # border depth 1: lit
        prr.glTexParameteri(prr.GL_TEXTURE_2D, prr.GL_TEXTURE_WRAP_T, GL_CLAMP_TO_BORDER)
        prr.glClear(prr.GL_DEPTH_BUFFER_BIT)
        prr.glViewport(0, 0, tex.width, tex.height)
        prr.glEnable(prr.GL_DEPTH_TEST)
        prr.glDepthMask(prr.GL_TRUE)
        prr.glDepthFunc(prr.GL_LESS)
        prr.glDepthRange(0.0, 1.0)
        prr.glDisable(prr.GL_CULL_FACE)
        prr.glDisable(prr.GL_BLEND)
        program = None
        for node in sorted((n for n in scene.mesh_nodes if n.name in casters), key=lambda n: n.name):
            for primitive in node.mesh.primitives:
                program = inner._get_primitive_program(primitive, flags, prr.ProgramFlags.NONE)
                program._bind()
                program.set_uniform("V", V)
                program.set_uniform("P", P)
                program.set_uniform("cam_pos", scene.get_pose(scene.main_camera_node)[:3, 3])
                inner._bind_and_draw_primitive(
                    primitive=primitive, pose=scene.get_pose(node), program=program, flags=prr.RenderFlags.DEPTH_ONLY
                )
                inner._reset_active_textures()
        if program is not None:
            program._unbind()
        prr.glFlush()
        fresh[tex] = token
        return None

    inner._update_context = update_context
    inner._shadow_mapping_pass = shadow_pass
    inner._get_light_cam_matrices = light_matrices


def shadow_camera(light_pose: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(V, P) of an orthographic light camera looking along a directional light (pose: +z towards
    the light) that holds the world box ``lo``-``hi`` (the casters) and everything they shade on the
    floor below: the light-space x/y fit the box (its shadows share those coordinates), the depth
    range is :data:`SHADOW_DEPTH_M` from just above the box."""
    R = np.asarray(light_pose, dtype=np.float64)[:3, :3]
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    centre = (lo + hi) / 2.0
    q = (corners - centre) @ R  # light frame coordinates
    x0, y0 = q[:, 0].min() - margin, q[:, 1].min() - margin
    x1, y1 = q[:, 0].max() + margin, q[:, 1].max() + margin
    top = q[:, 2].max() + margin
    pose = np.eye(4)
    pose[:3, :3] = R
    pose[:3, 3] = centre + R[:, 2] * top
    V = np.linalg.inv(pose)
    n, f = 0.0, SHADOW_DEPTH_M
    P = np.array(
        [
            [2 / (x1 - x0), 0, 0, -(x1 + x0) / (x1 - x0)],
            [0, 2 / (y1 - y0), 0, -(y1 + y0) / (y1 - y0)],
            [0, 0, -2 / (f - n), -(f + n) / (f - n)],
            [0, 0, 0, 1.0],
        ]
    )
    return V, P


def kelvin_rgb(kelvin: float | None) -> np.ndarray:
    """Linear RGB of a black body at ``kelvin`` (Tanner Helland's fit of the sRGB colours), scaled to
    Rec. 709 luminance 1 so that an intensity keeps its brightness; None is white (1, 1, 1)."""
    if kelvin is None:
        return np.ones(3)
    t = float(kelvin) / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * math.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307)
    srgb = np.clip(np.array([r, g, b]) / 255.0, 0.0, 1.0)
    lin = srgb**2.2
    return lin / float(lin @ np.array([0.2126, 0.7152, 0.0722]))


def import_pyrender() -> None:
    """Import pyrender and PyOpenGL's GL (0.2 s), its EGL bindings and the array handlers the first
    render loads (7 ms), without initialising EGL: a process that will fork renderers does it once,
    before forking. (pyrender's own EGL platform module is left for the first context: its presence
    is what :func:`has_gl_context` looks for.)"""
    import importlib

    import OpenGL.GL  # noqa: F401
    import pyrender  # noqa: F401

    for name in _FIRST_RENDER_MODULES:  # after pyrender, as a first context imports them (EGL's extension
        importlib.import_module(name)  # querier, registered earlier, would break pyrender's GL imports)


_FIRST_RENDER_MODULES = (
    "OpenGL.EGL",
    "OpenGL.arrays.ctypesarrays",
    "OpenGL.arrays.ctypesparameters",
    "OpenGL.arrays.ctypespointers",
    "OpenGL.arrays.lists",
    "OpenGL.arrays.numpymodule",
    "OpenGL.arrays.strings",
)


def has_gl_context() -> bool:
    """Whether this process has made an EGL context (which a forked child could not use)."""
    return bool(_OFFSCREEN or _REFERENCE) or "pyrender.platforms.egl" in sys.modules


@dataclass(frozen=True)
class Lamp:
    """A ceiling lamp at (x, y), hanging ``drop`` m below the ceiling: a point light, or with
    ``cone_deg`` a spot light shining down with that half-angle. ``intensity`` is the irradiance it
    gives the floor straight below (the sun's units); ``kelvin`` its colour temperature."""

    x: float
    y: float
    intensity: float = 1.5
    kelvin: float = 3000.0
    cone_deg: float | None = None
    drop: float = 0.1


@dataclass(frozen=True)
class Lighting:
    """Ambient light and one sun (directional light), sRGB-ish intensities.

    The rest is off by default: ``shadows`` (the sun casts the person's and the objects' shadows),
    ``sun_kelvin`` (its colour temperature; None = white), a window (a wide spot light through the wall
    towards ``window_azimuth_deg`` from the room centre, ``window_intensity`` = its irradiance at the
    centre) and ceiling ``lamps``.
    """

    ambient: float = 0.35
    sun_intensity: float = 3.0
    sun_azimuth_deg: float = 30.0
    sun_elevation_deg: float = 60.0
    shadows: bool = False
    sun_kelvin: float | None = None
    window_intensity: float = 0.0
    window_azimuth_deg: float = 0.0
    window_kelvin: float = 6500.0
    lamps: tuple[Lamp, ...] = ()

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


_RENDERER_SERIAL = itertools.count(1)


class Renderer:
    """A pyrender scene plus the shared offscreen context that draws it."""

    def __init__(self, intrinsics: Intrinsics, lighting: Lighting = Lighting(), znear: float = 0.05, zfar: float = 30.0) -> None:
        import pyrender

        self._pyrender = pyrender
        self.intrinsics = intrinsics
        self._offscreen = _offscreen(intrinsics.width, intrinsics.height)
        amb = float(lighting.ambient)
        self.scene = pyrender.Scene(bg_color=np.array([0.0, 0.0, 0.0, 0.0]), ambient_light=np.array([amb, amb, amb]))
        _install_pose_cache(self.scene)
        # OpenCV puts pixel centres at integer coordinates and rows downwards; OpenGL samples
        # pixel centres at i + 0.5 with rows upwards. These principal points make pixel (u, v)
        # see exactly the ray (u - cx) / fx, (v - cy) / fy of the OpenCV model.
        self._camera = pyrender.IntrinsicsCamera(
            fx=intrinsics.fx,
            fy=intrinsics.fy,
            cx=intrinsics.cx + 0.5,
            cy=intrinsics.height - 0.5 - intrinsics.cy,
            znear=znear,
            zfar=zfar,
        )
        self._camera_node = self.scene.add(self._camera, pose=np.eye(4))
        sun = pyrender.DirectionalLight(color=kelvin_rgb(lighting.sun_kelvin), intensity=float(lighting.sun_intensity))
        self._sun, self._sun_pose = sun, lighting.sun_pose()
        self.scene.add(sun, name="sun", pose=self._sun_pose)
        self.shadows = bool(lighting.shadows)
        if self.shadows:
            sun._generate_shadow_texture(SHADOW_MAP_SIZE)
        self._serial = next(_RENDERER_SERIAL)
        self._caster_version = 0
        self._shadow_token: tuple[int, int] | None = None
        self._lights: dict[str, tuple[object, np.ndarray]] = {}
        self._defines: dict[str, int] = {"POINTCOG_SUNS": 1}  # extra shader defines: the lights' counts
        self._looks: dict[str, tuple[np.ndarray | None, np.ndarray | None, tuple[float, float] | None]] = {}
        self._nodes: dict[str, Any] = {}  # pyrender nodes
        self._parts: dict[str, tuple[VisualPart, int]] = {}
        self._normals: dict[str, np.ndarray] = {}
        self._groups: dict[str, list[str]] = {}
        self.triangles = 0
        self._closed = False

    def add_part(
        self,
        key: str,
        part: VisualPart,
        instance_id: int,
        pose: np.ndarray | None = None,
        normals: np.ndarray | None = None,
        uv: np.ndarray | None = None,
        texture: np.ndarray | None = None,
        variation: tuple[float, float] | None = None,
    ) -> None:
        """Upload one part's mesh under a unique ``key`` with its instance-mask id.

        ``normals`` (per vertex) default to the mesh's own (trimesh's angle-weighted vertex normals).
        ``texture`` (sRGB uint8 (H, W, 3), repeated) with ``uv`` ((V, 2) texture coordinates) replaces the
        part's colour; ``variation`` = (amplitude, cells per metre) modulates its colour with solid value
        noise of world position (a material's mottling), where there is no texture.
        """
        if texture is not None:
            texture = np.asarray(texture)
            if uv is None or np.shape(uv) != (len(part.mesh.vertices), 2):
                raise ValueError(
                    f"part {key!r}: a texture needs uv of shape ({len(part.mesh.vertices)}, 2), got {None if uv is None else np.shape(uv)}"
                )
            if texture.dtype != np.uint8 or texture.ndim != 3 or texture.shape[2] != 3:
                raise ValueError(f"part {key!r}: texture must be sRGB uint8 (H, W, 3), got {texture.dtype} {texture.shape}")
        if texture is not None or variation is not None:
            self._looks[key] = (
                None if uv is None else np.asarray(uv, dtype=np.float32),
                texture,
                None if variation is None else (float(variation[0]), float(variation[1])),
            )
        if key in self._nodes:
            raise ValueError(f"a part with key {key!r} is already in the renderer")
        if not 0 < instance_id < 256:
            raise ValueError(f"instance id {instance_id} of part {key!r} must be in 1..255 (it is stored in the alpha channel)")
        node = _node(self._pyrender, key, self._mesh(key, part, instance_id, normals), _EYE4 if pose is None else pose)
        self.scene.add_node(node)
        self._nodes[key] = node
        self._parts[key] = (part, instance_id)
        if normals is not None:
            self._normals[key] = normals
        self.triangles += len(part.mesh.faces)
        if not key.startswith(tuple(g + "#" for g in NON_CASTERS)):
            self._caster_version += 1

    def add_light(self, key: str, light, pose: np.ndarray) -> None:  # noqa: ANN001  (a pyrender light)
        """Add a pyrender point or spot light (world pose, shining along its -z) under a unique ``key``."""
        if key in self._lights:
            raise ValueError(f"a light with key {key!r} is already in the renderer")
        pose = np.asarray(pose, dtype=np.float64)
        self.scene.add(light, name=f"light/{key}", pose=pose)
        self._lights[key] = (light, pose)
        spots = sum(isinstance(x, self._pyrender.SpotLight) for x, _ in self._lights.values())
        points = sum(isinstance(x, self._pyrender.PointLight) for x, _ in self._lights.values())
        suns = 1 + sum(isinstance(x, self._pyrender.DirectionalLight) for x, _ in self._lights.values())
        self._defines = {"POINTCOG_SUNS": suns, "POINTCOG_LAMPS": 1, "POINTCOG_POINT_LIGHTS": points, "POINTCOG_SPOT_LIGHTS": spots}

    def add_merged(self, key: str, items: list[tuple[VisualPart, int, np.ndarray]], pose: np.ndarray | None = None) -> None:
        """Upload rigidly attached parts as few meshes: one per (instance id, material).

        ``items`` are (part, instance id, 4x4 pose of the part in the group frame).
        Each draw call costs about 0.2 ms of Python in pyrender, so a 48-part person
        drawn as 8 meshes saves several milliseconds a frame. Move the group with
        :meth:`set_group_pose`; replace it with :meth:`remove_group` + ``add_merged``.
        The merge works on plain arrays (each part's vertex normals moved with it, as
        trimesh's ``apply_transform`` does), not on copies of trimesh objects.
        """
        if key in self._groups:
            raise ValueError(f"a group with key {key!r} is already in the renderer")
        groups: dict[tuple, list[tuple[trimesh.Trimesh, np.ndarray]]] = {}
        for part, instance_id, T in items:
            if part.vertex_colors is not None:
                raise ValueError(f"part {part.name!r} has vertex colours: upload it with add_part, add_merged merges by flat colour")
            material = (instance_id, tuple(float(c) for c in part.color), float(part.roughness), float(part.metallic), part.instance)
            groups.setdefault(material, []).append((part.mesh, np.asarray(T, dtype=np.float64)))
        keys = []
        ordered = sorted(groups.items(), key=lambda kv: kv[0][:4])
        for j, ((instance_id, color, roughness, metallic, instance), members) in enumerate(ordered):
            sub = f"{key}#{j}"
            vertices, faces, normals = _merged_arrays(members)
            mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
            self.add_part(sub, VisualPart(sub, mesh, color, instance, roughness, metallic), instance_id, pose, normals=normals)
            keys.append(sub)
        self._groups[key] = keys

    def add_skinned(self, key: str, items: list[tuple[VisualPart, int]]) -> None:
        """Upload already-posed meshes (a skinned body) as one group, each with its own instance id;
        their vertex normals are the meshes' own (computed on the whole body, so seams stay smooth)."""
        if key in self._groups:
            raise ValueError(f"a group with key {key!r} is already in the renderer")
        keys = []
        for j, (part, instance_id) in enumerate(items):
            sub = f"{key}#{j}"
            self.add_part(sub, part, instance_id)
            keys.append(sub)
        self._groups[key] = keys

    def set_group_pose(self, key: str, pose: np.ndarray) -> None:
        for sub in self._groups[key]:
            self.scene.set_pose(self._nodes[sub], pose)
        if key not in NON_CASTERS:
            self._caster_version += 1

    def remove_group(self, key: str) -> None:
        """Take a group out of the scene and free its GPU buffers."""
        for sub in self._groups.pop(key):
            node = self._nodes.pop(sub)
            part, _ = self._parts.pop(sub)
            self.triangles -= len(part.mesh.faces)
            self._normals.pop(sub, None)
            self._looks.pop(sub, None)
            self._free([node.mesh])
            self.scene.remove_node(node)
        if key not in NON_CASTERS:
            self._caster_version += 1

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

    def _mesh(self, key: str, part: VisualPart, instance_id: int, normals: np.ndarray | None = None):  # -> pyrender.Mesh
        pr = self._pyrender
        rgb = np.clip(np.asarray(part.color, dtype=np.float64), 0.0, 1.0)
        material = pr.MetallicRoughnessMaterial(
            # sRGB -> linear (the shader re-applies gamma); alpha carries the instance id
            baseColorFactor=np.array([*(rgb**2.2), instance_id / 255.0]),
            metallicFactor=float(part.metallic),
            roughnessFactor=float(part.roughness),
            alphaMode="OPAQUE",
        )
        mesh = part.mesh
        colors = None
        if part.vertex_colors is not None:  # sRGB -> linear, as the base colour; alpha stays the material's
            colors = (np.clip(np.asarray(part.vertex_colors, dtype=np.float32), 0.0, 1.0) ** 2.2).astype(np.float32)
            if colors.shape != (len(mesh.vertices), 3):
                raise ValueError(f"part {key!r}: vertex_colors has shape {colors.shape}, expected ({len(mesh.vertices)}, 3)")
        uv, uv1 = None, None
        look = self._looks.get(key)
        if look is not None:
            uv, texture, variation = look
            if texture is not None:
                # the texture carries the colour: the factor keeps only the instance id (alpha)
                material.baseColorFactor = np.array([1.0, 1.0, 1.0, instance_id / 255.0])
                source = _rgbx(texture)
                tex = pr.Texture(source=source, source_channels="RGBA" if source.shape[2] == 4 else "RGB")
                tex._add_to_context = types.MethodType(_add_texture_to_context, tex)
                material.baseColorTexture = tex
            elif variation is not None:
                uv = None
                uv1 = np.tile(np.array(variation, dtype=np.float32), (len(mesh.vertices), 1))
        primitive = pr.Primitive(
            positions=np.asarray(mesh.vertices, dtype=np.float32),
            normals=np.asarray(mesh_vertex_normals(mesh) if normals is None else normals, dtype=np.float32),
            texcoord_0=uv,
            texcoord_1=uv1,
            color_0=colors,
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
            scene.add(self._mesh(key, part, instance_id, self._normals.get(key)), pose=self.scene.get_pose(self._nodes[key]))
        scene.add(self._camera, pose=np.asarray(T_world_camera, dtype=np.float64) @ CV_TO_GL)
        # a fresh sun: ours may hold a shadow map of this context (stock pyrender draws no shadows by default)
        scene.add(pr.DirectionalLight(color=self._sun.color, intensity=self._sun.intensity), pose=self._sun_pose)
        for light, pose in self._lights.values():
            scene.add(light, pose=pose)
        return scene

    def set_pose(self, key: str, pose: np.ndarray) -> None:
        self.scene.set_pose(self._nodes[key], pose)

    def has_group(self, key: str) -> bool:
        return key in self._groups

    def render(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One pass: sRGB colour (H,W,3 uint8), metric z-depth (H,W float32, 0 = nothing)
        and instance ids (H,W uint16, 0 = nothing) for a camera pose in the OpenCV optical frame."""
        self._check_open()
        self.scene.set_pose(self._camera_node, np.asarray(T_world_camera, dtype=np.float64) @ CV_TO_GL)
        flags = self._pyrender.RenderFlags.RGBA
        if self.shadows:
            self._fit_shadow()
            flags |= self._pyrender.RenderFlags.SHADOWS_DIRECTIONAL
        self._offscreen._renderer._program_cache.extra = self._defines
        try:
            rgba, depth = self._offscreen.render(self.scene, flags=flags)
        except Exception as exc:
            raise RendererError(f"pyrender failed to render ({type(exc).__name__}: {exc}); {EGL_HINT}") from exc
        rgb, ids = split_rgba(rgba)
        return rgb, np.asarray(depth, dtype=np.float32), ids

    def _fit_shadow(self) -> None:
        """Give the sun a light camera around the current casters, with a token that changes with them."""
        token = (self._serial, self._caster_version)
        if self._shadow_token == token:
            return
        self._shadow_token = token
        prefixes = tuple(g + "#" for g in NON_CASTERS)
        casters = {k for k in self._nodes if not k.startswith(prefixes)}
        boxes = []
        for k in casters:
            v = np.asarray(self._parts[k][0].mesh.vertices, dtype=np.float64)
            T = self.scene.get_pose(self._nodes[k])
            w = v @ T[:3, :3].T + T[:3, 3]
            boxes += [w.min(axis=0), w.max(axis=0)]
        if boxes:
            b = np.array(boxes)
            lo, hi = b.min(axis=0), b.max(axis=0)
        else:
            lo, hi = np.array([-0.1, -0.1, 0.0]), np.array([0.1, 0.1, 0.1])
        V, P = shadow_camera(self._sun_pose, lo, hi)
        self._sun._pointcog_shadow = (V, P, token, frozenset(casters))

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
        self._normals.clear()
        self._looks.clear()
        self._lights.clear()
        self._groups.clear()
        self.scene.clear()
