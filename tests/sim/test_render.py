"""Renderer features checked on a plain quad in front of the camera."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from pointcog.types import Intrinsics
from sim.sensor.render import Renderer
from sim.world.parts import VisualPart


def _quad(z: float = 2.0) -> trimesh.Trimesh:
    """A 4 m square at depth z in the optical frame, facing the camera (its normal is -z): it fills the view."""
    v = np.array([[-2.0, -2.0, z], [2.0, -2.0, z], [2.0, 2.0, z], [-2.0, 2.0, z]])
    return trimesh.Trimesh(v, np.array([[0, 2, 1], [0, 3, 2]]), process=False)


def _render(part: VisualPart) -> tuple[np.ndarray, np.ndarray]:
    r = Renderer(Intrinsics.kinect_v1(160, 120))
    try:
        r.add_part("quad", part, 7)
        rgb, _, ids = r.render(np.eye(4))
    finally:
        r.close()
    return rgb, ids


def test_vertex_colours_multiply_the_base_colour_and_leave_the_instance_ids():
    flat_rgb, flat_ids = _render(VisualPart("q", _quad(), (0.8, 0.2, 0.1), "human"))
    colours = np.tile([0.8, 0.2, 0.1], (4, 1))
    vc_rgb, vc_ids = _render(VisualPart("q", _quad(), (1.0, 1.0, 1.0), "human", vertex_colors=colours))
    assert (flat_ids == 7).all() and np.array_equal(vc_ids, flat_ids)
    assert np.abs(vc_rgb.astype(int) - flat_rgb).max() <= 1  # float32 vs float64 rounding of the same colour
    left_dark = np.array([[0.1, 0.1, 0.1], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.1, 0.1, 0.1]])
    rgb, _ = _render(VisualPart("q", _quad(), (1.0, 1.0, 1.0), "human", vertex_colors=left_dark))
    assert rgb[60, 10].mean() < rgb[60, 80].mean() < rgb[60, 150].mean()  # interpolated across the quad


def test_vertex_colours_of_the_wrong_shape_are_refused_by_name():
    with pytest.raises(ValueError, match="part 'quad': vertex_colors has shape"):
        _render(VisualPart("q", _quad(), (1.0, 1.0, 1.0), "human", vertex_colors=np.ones((3, 3))))


def _box(centre: tuple[float, float, float], size: float = 0.5) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(size, size, size), transform=trimesh.transformations.translation_matrix(centre))


def _draws(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts pyrender's draw calls from now on (one entry per draw)."""
    import pyrender.renderer as prr

    calls: list[int] = []
    original = prr.glDrawElementsInstanced

    def counted(*args):  # noqa: ANN002, ANN202
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(prr, "glDrawElementsInstanced", counted)
    return calls


def test_a_part_behind_the_camera_is_not_drawn_and_changes_no_byte(monkeypatch: pytest.MonkeyPatch):
    r = Renderer(Intrinsics.kinect_v1(160, 120))
    try:
        r.add_part("quad", VisualPart("q", _quad(), (0.6, 0.5, 0.4), "floor"), 3)
        r.add_part("front", VisualPart("f", _box((0.3, 0.0, 1.0)), (0.2, 0.7, 0.2), "human"), 5)
        before = r.render(np.eye(4))
        r.add_part("behind", VisualPart("b", _box((0.0, 0.0, -1.0)), (0.9, 0.1, 0.1), "human"), 6)
        r.add_part("left", VisualPart("l", _box((-30.0, 0.0, 2.0)), (0.9, 0.1, 0.1), "human"), 8)
        draws = _draws(monkeypatch)
        after = r.render(np.eye(4))
    finally:
        r.close()
    assert len(draws) == 2  # the quad and the box in front; the two out of view are left out
    assert 5 in after[2] and 3 in after[2]
    for a, b in zip(before, after):
        assert np.array_equal(a, b)


def test_a_box_grazing_the_view_is_kept():
    import pyrender

    from sim.sensor.render import _box_corners, _outside_view

    camera = pyrender.IntrinsicsCamera(100.0, 100.0, 80.0, 60.0, znear=0.05, zfar=30.0)
    P = camera.get_projection_matrix(160, 120)
    V = np.eye(4)  # GL camera at the origin looking down -z; the right edge of the view is x = 0.8 |z|
    mesh = pyrender.Mesh.from_trimesh(_box((0.0, 0.0, 0.0), 0.2))
    corners = _box_corners(mesh)
    edge = 0.8 * 2.1  # the right edge of the view at the box's far face (z = -2.1)

    def at(left: float) -> np.ndarray:  # the box with its left face at x = left
        return trimesh.transformations.translation_matrix((left + 0.1, 0.0, -2.0))

    assert not _outside_view(corners, P @ V, at(edge - 1e-3))  # a sliver in view
    assert not _outside_view(corners, P @ V, at(edge + 1e-6))  # within float32 reach of the edge: kept
    assert _outside_view(corners, P @ V, at(edge + 0.02))
    assert _outside_view(corners, P @ V, trimesh.transformations.translation_matrix((0.0, 0.0, 1.0)))  # behind
    assert not _outside_view(corners, P @ V, trimesh.transformations.translation_matrix((0.0, 0.0, -2.0)))


def test_split_rgba_gives_numpy_s_bytes_for_flipped_views_and_plain_images():
    from sim.sensor.render import split_rgba

    raw = np.random.default_rng(3).integers(0, 256, (48, 64, 4), dtype=np.uint8)
    for rgba in (raw[::-1], raw, raw[:, ::2]):
        rgb, ids = split_rgba(rgba)
        assert rgb.flags.c_contiguous and ids.dtype == np.uint16
        assert np.array_equal(rgb, rgba[:, :, :3]) and np.array_equal(ids, rgba[:, :, 3])


def test_materials_drawn_in_turn_by_two_renderers_keep_their_own_colours():
    """The shared context's programs keep uniforms between draws; each draw still gets its own values."""
    red, _ = _render(VisualPart("q", _quad(), (0.9, 0.1, 0.1), "human"))
    blue, _ = _render(VisualPart("q", _quad(), (0.1, 0.1, 0.9), "human"))
    red_again, _ = _render(VisualPart("q", _quad(), (0.9, 0.1, 0.1), "human"))
    assert int(red[60, 80, 0]) - int(red[60, 80, 2]) > 80 and int(blue[60, 80, 2]) - int(blue[60, 80, 0]) > 80
    assert np.array_equal(red, red_again)


def test_lamps_take_their_shader_slots_in_name_order_whatever_the_set_order(monkeypatch: pytest.MonkeyPatch):
    """pyrender keeps lights in a set; the slot a lamp gets (and so the order of the shader's sums) must not
    follow the set's order, or two processes render a two-lamp room a few pixels apart."""
    import pyrender

    import sim.sensor.render
    from sim.sensor.render import _NamedLightOrder

    frames, slots = [], []

    class Spy(_NamedLightOrder):  # records the order the lights are bound in, draw by draw
        def __init__(self, scene) -> None:  # noqa: ANN001
            super().__init__(scene)
            slots[-1].append([n.name for n in self.light_nodes])

    for reverse in (False, True):
        r = Renderer(Intrinsics.kinect_v1(160, 120))
        try:
            r.add_part("quad", VisualPart("q", _quad(), (0.6, 0.5, 0.4), "floor"), 3)
            for key, x, power in (("lamp0", 0.7, 0.37), ("lamp1", -0.4, 1.3)):
                pose = np.eye(4)
                pose[:3, 3] = (x, 0.1, 0.6)
                r.add_light(key, pyrender.PointLight(color=np.array([1.0, 0.8, 0.6]), intensity=power), pose)
            order = sorted(r.scene.light_nodes, key=lambda n: n.name, reverse=reverse)
            with monkeypatch.context() as m:
                m.setattr(pyrender.Scene, "light_nodes", property(lambda self, order=order: list(order)))
                m.setattr(sim.sensor.render, "_NamedLightOrder", Spy)
                slots.append([])
                frames.append(r.render(np.eye(4))[0])
        finally:
            r.close()
    assert slots[0] == slots[1] == [["light/lamp0", "light/lamp1", "sun"]]  # one draw, name order both times
    assert np.array_equal(frames[0], frames[1])


@pytest.mark.parametrize("name", ["demo", "realistic"])
def test_the_unrolled_sun_loop_gives_the_bytes_of_the_uniform_count_loop(scenes_dir, name):
    """POINTCOG_SUNS only fixes the loop's count at compile time: frames must keep their bytes without it."""
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    with Simulation(load_scene(scenes_dir / f"{name}.yaml"), collisions=False) as sim:
        T = sim.robot.T_world_camera()
        unrolled = sim.renderer.render(T)
        defines = sim.renderer._defines
        sim.renderer._defines = {k: v for k, v in defines.items() if k != "POINTCOG_SUNS"}
        try:
            looped = sim.renderer.render(T)
        finally:
            sim.renderer._defines = defines
    for a, b in zip(unrolled, looped):
        assert np.array_equal(a, b)


def test_vertex_normals_match_trimesh_on_regular_and_degenerate_meshes():
    from sim.sensor.render import vertex_normals

    rng = np.random.default_rng(5)
    v = rng.normal(size=(40, 3))
    f = rng.integers(0, 30, size=(60, 3))
    f[:4, 1] = f[:4, 0]  # zero-area faces; vertices 30-39 unreferenced
    v[20] = v[21]  # a zero-length edge
    meshes = [trimesh.creation.icosphere(2), trimesh.creation.cylinder(0.1, 0.3, sections=12), trimesh.Trimesh(v, f, process=False)]
    for mesh in meshes:
        got = vertex_normals(mesh.vertices, mesh.faces)
        assert got.shape == (len(mesh.vertices), 3) and got.flags.c_contiguous
        assert np.allclose(got, mesh.vertex_normals, atol=1e-12)
    assert not vertex_normals(v, f)[30:].any()


def _textured_quad_frame(uv: np.ndarray, texture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The colour and id images of the view-filling quad (id 7) with ``texture`` mapped by ``uv``."""
    r = Renderer(Intrinsics.kinect_v1(160, 120))
    try:
        r.add_part("quad", VisualPart("q", _quad(), (1.0, 1.0, 1.0), "floor"), 7, uv=uv, texture=texture)
        rgb, _, ids = r.render(np.eye(4))
    finally:
        r.close()
    return rgb, ids


def test_a_texture_uploaded_with_alpha_renders_the_bytes_of_its_rgb_upload(monkeypatch):
    import sim.sensor.render as render

    texture = np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    uv = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]])  # repeated three times across the quad

    rgba_rgb, rgba_ids = _textured_quad_frame(uv, texture)
    monkeypatch.setattr(render, "_rgbx", lambda t: t)  # the plain RGB upload
    rgb, ids = _textured_quad_frame(uv, texture)
    assert rgba_rgb.tobytes() == rgb.tobytes() and np.array_equal(rgba_ids, ids) and (ids == 7).all()
    assert rgb.std() > 20  # the texture's noise shows


def _gl_mipmaps(image: np.ndarray) -> list[np.ndarray]:
    """The mipmap levels 1.. that this process's GL driver makes of an RGBA uint8 ``image`` (glGenerateMipmap)."""
    from OpenGL import GL

    import sim.sensor.render as render

    render._offscreen(160, 120)._platform.make_current()
    tex = GL.glGenTextures(1)
    try:
        GL.glBindTexture(GL.GL_TEXTURE_2D, tex)
        h, w = image.shape[:2]
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGBA, w, h, 0, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, np.ascontiguousarray(image))
        GL.glGenerateMipmap(GL.GL_TEXTURE_2D)
        levels = []
        while h > 1 or w > 1:
            h, w = max(1, h // 2), max(1, w // 2)
            raw = GL.glGetTexImage(GL.GL_TEXTURE_2D, len(levels) + 1, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
            levels.append(np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 4))
        return levels
    finally:
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        GL.glDeleteTextures([tex])


def test_mipmap_chain_is_the_llvmpipe_mipmaps_bit_for_bit():
    from sim.sensor.render import _cpu_mipmaps, _offscreen, mipmap_chain

    _offscreen(160, 120)._platform.make_current()
    if not _cpu_mipmaps():
        pytest.skip("the GL renderer is not llvmpipe: mipmap_chain is used only there")
    rng = np.random.default_rng(5)
    for shape in [(512, 512), (64, 256), (256, 8), (1, 16), (16, 1), (2, 2)]:
        image = rng.integers(0, 256, (*shape, 4), dtype=np.uint8)
        ours, gl = mipmap_chain(image), _gl_mipmaps(image)
        assert [m.shape for m in ours] == [m.shape for m in gl], shape
        assert all(np.array_equal(a, b) for a, b in zip(ours, gl)), shape
    flat = np.full((4, 4, 4), [10, 11, 250, 255], dtype=np.uint8)
    flat[0, 0] = [11, 12, 251, 255]  # one texel a step above: its pairs average up, as rounding half up does
    assert mipmap_chain(flat)[0][0, 0].tolist() == [11, 12, 251, 255] and mipmap_chain(flat)[0][1, 1].tolist() == [10, 11, 250, 255]


def test_a_texture_with_cpu_mipmaps_renders_the_bytes_of_gl_mipmaps(monkeypatch):
    import sim.sensor.render as render

    texture = np.random.default_rng(2).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    uv = np.array([[0.0, 0.0], [9.0, 0.0], [9.0, 9.0], [0.0, 9.0]])  # minified: the frame samples the smaller levels

    def frame() -> np.ndarray:
        return _textured_quad_frame(uv, texture)[0]

    uploads: list[int] = []
    original = render.mipmap_chain
    monkeypatch.setattr(render, "mipmap_chain", lambda image: uploads.append(1) or original(image))
    ours = frame()
    monkeypatch.setattr(render, "_cpu_mipmaps", lambda: False)  # pyrender's upload with glGenerateMipmap
    gl = frame()
    assert ours.tobytes() == gl.tobytes() and ours.std() > 5
    if not uploads:
        pytest.skip("the GL renderer is not llvmpipe: pyrender's own upload was used both times")
    monkeypatch.setattr(render, "_cpu_mipmaps", lambda: True)
    monkeypatch.setattr(render, "mipmap_chain", lambda image: [np.zeros_like(m) for m in original(image)])
    assert frame().mean() < ours.mean() / 2  # the frame does sample the uploaded levels: black ones darken it
