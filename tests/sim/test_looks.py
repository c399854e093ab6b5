"""The realistic look: textures, object variation, shadows, lamps, window, colour camera; all off by default."""

from __future__ import annotations

import copy
import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pointcog.types import INSTANCE_IDS
from sim.scene.sampler import SAMPLER_PRESETS, sample_scene
from sim.scene.spec import SceneError, load_scene, parse_scene
from sim.sensor.kinect import PROFILES, SensorProfile, apply_color_look, apply_color_model
from sim.sensor.textures import FLOOR_TEXTURES, WALL_TEXTURES, make_texture
from sim.world.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]


def _demo(**sections) -> dict:
    d = yaml.safe_load((ROOT / "scenes" / "demo.yaml").read_text())
    d["sensor"] = {"profile": "clean"}
    for name, fields in sections.items():
        d.setdefault(name, {}).update(fields)
    return d


def _render(d: dict):
    with Simulation(parse_scene(copy.deepcopy(d)), collisions=False) as sim:
        f = sim.render(0)
        return f.frame.rgb, f.mask, f.clean_depth, sim


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


ALL_ON = {
    "room": {"floor_texture": "tiles", "wall_texture": "panels", "object_variation": 0.2},
    "lighting": {
        "shadows": True,
        "sun_kelvin": 5000,
        "window_intensity": 1.0,
        "window_azimuth_deg": 90,
        "lamps": [{"x": 2.5, "y": 0.0, "intensity": 1.0, "kelvin": 2800, "cone_deg": 50}],
    },
    "sensor": {"profile": "kinect-look"},
}


def test_default_fields_change_nothing():
    flat = _demo()
    explicit = _demo(room={"object_variation": 0.0}, lighting={"shadows": False, "window_intensity": 0.0, "lamps": []})
    a, b = parse_scene(flat), parse_scene(explicit)
    assert a == b and a.to_dict() == b.to_dict()
    assert "floor_texture" not in a.to_dict()["room"] and "shadows" not in a.to_dict()["lighting"]
    for preset in ("mannequin", "train", "held-out"):  # the presets without the look
        d = sample_scene(5, 0, SAMPLER_PRESETS[preset]).to_dict()
        assert set(d["room"]) == {"size", "floor_color", "wall_color"}
        assert set(d["lighting"]) == {"ambient", "sun_intensity", "sun_azimuth_deg", "sun_elevation_deg"}


def test_textured_scene_is_byte_identical_twice_and_in_a_subprocess():
    d = _demo(**{k: v for k, v in ALL_ON.items() if k != "sensor"})
    rgb, mask, depth, _ = _render(d)
    rgb2, mask2, depth2, _ = _render(d)
    here = _digest(rgb, mask, depth)
    assert here == _digest(rgb2, mask2, depth2)
    code = (
        f"import sys, json, yaml, hashlib, numpy as np; sys.path.insert(0, {str(ROOT)!r})\n"
        "from tests.sim.test_looks import _render, _digest\n"
        "d = json.loads(sys.stdin.read()); rgb, mask, depth, _ = _render(d); print(_digest(rgb, mask, depth))"
    )
    import json

    out = subprocess.run([sys.executable, "-c", code], input=json.dumps(d), capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip().splitlines()[-1] == here


def test_realistic_frame_with_camera_look_is_deterministic():
    sc = load_scene(ROOT / "scenes" / "realistic.yaml")
    with Simulation(sc, collisions=False) as sim:
        a = sim.render(3)
        b = sim.render(3)
        assert sim.profile.name == "kinect-look"
    assert np.array_equal(a.frame.rgb, b.frame.rgb) and np.array_equal(a.frame.depth, b.frame.depth)


def test_mask_and_depth_unchanged_by_textures_shadows_and_lamps():
    _, mask, depth, _ = _render(_demo())
    for extra in (ALL_ON, {"room": {"floor_texture": "wood", "wall_texture": "wallpaper"}}, {"lighting": {"shadows": True}}):
        rgb2, mask2, depth2, _ = _render(_demo(**{k: v for k, v in extra.items() if k != "sensor"}))
        assert np.array_equal(mask, mask2)  # bit for bit: textures and shadows never touch alpha
        assert np.array_equal(depth, depth2)


def test_shadows_darken_the_floor_under_the_person_and_objects():
    light = {"sun_azimuth_deg": 180.0, "sun_elevation_deg": 40.0}  # the sun behind the person: shadows towards the robot
    rgb0, mask, depth, sim = _render(_demo(lighting=light))
    rgb1, _, _, _ = _render(_demo(lighting={**light, "shadows": True}))
    floor = mask == INSTANCE_IDS["floor"]
    lum0 = rgb0.astype(float).mean(axis=2)
    lum1 = rgb1.astype(float).mean(axis=2)
    assert not (lum1[floor] > lum0[floor] + 1).any()  # a shadow never brightens
    dark = floor & (lum1 < 0.8 * lum0)
    assert dark.sum() > 500
    # the darkened floor lies within a shadow's reach of the person or an object (none is > 1.9 m tall)
    intr, T = sim.intrinsics, sim.robot.T_world_camera()
    v, u = np.nonzero(dark)
    z = depth[v, u]
    pc = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
    pw = pc @ T[:3, :3].T + T[:3, 3]
    casters = np.array([[o.x, o.y] for o in sim.scene.objects] + [[sim.scene.human.x, sim.scene.human.y]])
    near = np.min(np.linalg.norm(pw[:, None, :2] - casters[None], axis=2), axis=1)
    reach = 1.9 / np.tan(np.radians(40.0)) + 0.5
    assert (near < reach).all()
    assert (lum0[dark] - lum1[dark]).mean() > 15  # sRGB levels: the sun's share of the light is gone


def test_each_texture_kind_differs_from_the_others_and_from_flat():
    rgb_flat, mask, _, _ = _render(_demo())
    floor, wall = mask == INSTANCE_IDS["floor"], mask == INSTANCE_IDS["wall"]
    seen = {"flat": rgb_flat}
    for kind in FLOOR_TEXTURES:
        seen[kind], _, _, _ = _render(_demo(room={"floor_texture": kind}))
    for kind in WALL_TEXTURES:
        seen[kind], _, _, _ = _render(_demo(room={"wall_texture": kind}))
    for group, region in ((("flat",) + FLOOR_TEXTURES, floor), (("flat",) + WALL_TEXTURES, wall)):
        for i, a in enumerate(group):
            for b in group[i + 1 :]:
                diff = np.abs(seen[a][region].astype(int) - seen[b][region].astype(int)).mean()
                assert diff > 0.5, (a, b, diff)  # mean sRGB levels over the region (paint is the subtlest)

    def grain(img: np.ndarray) -> float:  # mean step between horizontal floor neighbours: the pattern, not the light
        both = floor[:, 1:] & floor[:, :-1]
        return float(np.abs(np.diff(img.astype(float), axis=1))[both].mean())

    for kind in FLOOR_TEXTURES:  # the floor is patterned, not a flat colour
        assert grain(seen[kind]) > 5 * grain(rgb_flat) + 0.05, (kind, grain(seen[kind]), grain(rgb_flat))


def test_textures_are_seeded_seamless_and_rgb():
    for kind in FLOOR_TEXTURES + WALL_TEXTURES:
        a = make_texture(kind, (0.5, 0.45, 0.4), np.random.default_rng(3))
        b = make_texture(kind, (0.5, 0.45, 0.4), np.random.default_rng(3))
        c = make_texture(kind, (0.5, 0.45, 0.4), np.random.default_rng(4))
        assert a.shape == (512, 512, 3) and a.dtype == np.uint8
        assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError, match="unknown texture kind"):
        make_texture("marble", (0.5, 0.5, 0.5), np.random.default_rng(0))


def test_object_variation_changes_only_the_objects():
    rgb0, mask, _, _ = _render(_demo())
    rgb1, _, _, _ = _render(_demo(room={"object_variation": 0.3}))
    objects = mask >= 10
    assert np.abs(rgb1[objects].astype(int) - rgb0[objects]).mean() > 2
    assert np.array_equal(rgb1[~objects], rgb0[~objects])


def test_lamps_and_window_light_the_room():
    rgb0, mask, _, _ = _render(_demo())
    lit, _, _, _ = _render(_demo(lighting={"lamps": [{"x": 2.0, "y": 0.0, "intensity": 2.0}], "window_intensity": 1.5}))
    assert lit.astype(float).mean() > rgb0.astype(float).mean() + 5
    warm, _, _, _ = _render(_demo(lighting={"sun_kelvin": 2500}))
    wall = mask == INSTANCE_IDS["wall"]
    r, b = warm[wall][:, 0].astype(float).mean(), warm[wall][:, 2].astype(float).mean()
    assert r > b + 10  # a warm sun tints the walls


@pytest.mark.parametrize(
    "section,field,value,message",
    [
        ("room", "floor_texture", "marble", "unknown value 'marble'"),
        ("room", "wall_texture", 3, "must be a string"),
        ("room", "object_variation", 0.9, "out of range"),
        ("lighting", "shadows", "yes", "must be true or false"),
        ("lighting", "sun_kelvin", 500, "out of range"),
        ("lighting", "window_intensity", -1, "out of range"),
        ("sensor", "white_balance", [1.0, 1.0], "must be a list of 3 numbers"),
        ("sensor", "blur_sigma", 9, "out of range"),
        ("sensor", "vignette", float("nan"), "must be finite"),
        ("sensor", "exposure_ev", "bright", "must be a number"),
    ],
)
def test_bad_look_fields_are_named(section, field, value, message):
    with pytest.raises(SceneError) as info:
        parse_scene(_demo(**{section: {field: value}}))
    assert any(p.field.startswith(f"{section}.{field}") and message in p.message for p in info.value.problems), str(info.value)


def test_bad_lamps_are_named():
    with pytest.raises(SceneError) as info:
        parse_scene(_demo(lighting={"lamps": [{"x": 1.0}, {"x": 0, "y": 0, "kelvin": 100}, {"x": 0, "y": 0, "colour": 1}]}))
    fields = {p.field for p in info.value.problems}
    assert {"lighting.lamps[0].y", "lighting.lamps[1].kelvin", "lighting.lamps[2].colour"} <= fields
    with pytest.raises(SceneError, match="lighting.lamps: at most 3"):
        parse_scene(_demo(lighting={"lamps": [{"x": 0, "y": 0}] * 4}))


def test_colour_look_profile():
    rgb = np.random.default_rng(0).integers(0, 256, size=(48, 64, 3), dtype=np.uint8)
    plain = SensorProfile("plain", rgb_noise_sigma=0.0)
    assert apply_color_look(rgb, plain) is rgb
    look = PROFILES["kinect-look"]
    out = apply_color_look(rgb, look)
    assert out.shape == rgb.shape and out.dtype == np.uint8 and not np.array_equal(out, rgb)
    assert out.astype(float).std() < rgb.astype(float).std()  # blurred
    warm = apply_color_look(np.full((8, 8, 3), 128, np.uint8), SensorProfile("wb", white_balance=(1.2, 1.0, 0.8)))
    assert warm[0, 0, 0] > 128 > warm[0, 0, 2] and warm[0, 0, 1] == 128
    a = apply_color_model(rgb, look, np.random.default_rng(5))
    b = apply_color_model(rgb, look, np.random.default_rng(5))
    assert np.array_equal(a, b)
    for bad in ({"white_balance": (1.0, 0.0, 1.0)}, {"exposure_ev": 9.0}, {"blur_sigma": -1.0}, {"vignette": 1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            SensorProfile("bad", **bad)


@pytest.mark.parametrize("h, w", [(480, 640), (479, 641), (1, 2), (2, 3), (5, 4)])
def test_vignette_map_equals_the_whole_frame_formula(h, w):
    """The mirrored quadrant gives the bytes of 1 - strength (r / r_corner)^2 worked out at every texel."""
    from sim.sensor.kinect import _vignette_map

    v = (np.arange(h, dtype=np.float64) - (h - 1) / 2.0)[:, None]
    u = (np.arange(w, dtype=np.float64) - (w - 1) / 2.0)[None, :]
    corner = (w - 1) ** 2 / 4.0 + (h - 1) ** 2 / 4.0
    for strength in (0.05, 0.23, 0.371):
        expected = np.rint(255.0 * (1.0 - strength * (u * u + v * v) / corner)).astype(np.uint8)
        got = _vignette_map(h, w, strength)
        assert got.shape == (h, w, 3) and all(np.array_equal(got[..., c], expected) for c in range(3))
    assert _vignette_map(480, 640, 0.3)[0, 0, 0] == round(255 * 0.7) and _vignette_map(480, 640, 0.3)[240, 320, 0] == 255


def test_realistic_sampler_draws_the_look_from_its_seed():
    cfg = SAMPLER_PRESETS["realistic"]
    scenes = [sample_scene(8, i, cfg) for i in range(6)]
    assert scenes == [sample_scene(8, i, cfg) for i in range(6)]
    assert all(s.room.floor_texture in FLOOR_TEXTURES and s.room.wall_texture in WALL_TEXTURES for s in scenes)
    assert all(0 < s.room.object_variation <= 0.25 and s.sensor.blur_sigma is not None for s in scenes)
    assert any(s.lighting.shadows for s in scenes)
    assert all(len(s.lighting.lamps) + (s.lighting.window_intensity > 0) <= 2 for s in scenes)
    for s in scenes:
        assert parse_scene(s.to_dict()) == s  # the YAML reproduces it
    # the look has its own stream: the layout, person and light of "mannequin" (no look) stay as they were
    base = sample_scene(8, 0, SAMPLER_PRESETS["mannequin"])
    assert (scenes[0].human, scenes[0].objects, scenes[0].robot) == (base.human, base.objects, base.robot)
    assert scenes[0].lighting.sun_azimuth_deg == base.lighting.sun_azimuth_deg
