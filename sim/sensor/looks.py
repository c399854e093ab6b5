"""The optional looks of a scene, put together for :class:`sim.world.simulation.Simulation`: the room's
textured floor and walls, its lamps and window light, the objects' material variation and the
colour camera's settings from the scene's sensor fields.

All of it is off unless the scene asks for it (``room.floor_texture``, ``room.wall_texture``,
``room.object_variation``, ``lighting.lamps``, ``lighting.window_intensity``, ``sensor.white_balance``
and the like), so scenes without those fields build exactly what they always did. Random choices
come from the scene seed's own "look" streams, which nothing else reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import trimesh

from sim.rng import stream
from sim.sensor.kinect import SensorProfile
from sim.sensor.render import Lighting, Renderer, kelvin_rgb
from sim.sensor.textures import make_texture, period
from sim.world.parts import VisualPart

#: Variation frequencies (noise cells per metre) an object's material is drawn from.
VARIATION_CELLS = (3.0, 14.0)


@dataclass(frozen=True)
class TexturedRoom:
    """Textured parts (key, part, instance id, uv, texture) and the names of the flat parts they replace."""

    parts: tuple[tuple[str, VisualPart, int, np.ndarray, np.ndarray], ...]
    replaced: frozenset[str]

    def __bool__(self) -> bool:
        return bool(self.parts)


def _merge(items: list[tuple[VisualPart, int, np.ndarray]]) -> trimesh.Trimesh:
    """The parts' meshes (each already in world coordinates, identity poses) as one mesh."""
    sizes = np.cumsum([0] + [len(p.mesh.vertices) for p, _, _ in items[:-1]])
    vertices = np.concatenate([np.asarray(p.mesh.vertices, dtype=np.float64) for p, _, _ in items])
    faces = np.concatenate([np.asarray(p.mesh.faces) + o for (p, _, _), o in zip(items, sizes)])
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)


def textured_room(seed: int, room, items: list[tuple[VisualPart, int, np.ndarray]]) -> TexturedRoom:  # noqa: ANN001
    """Textured floor and walls for ``room`` (a :class:`sim.scene.spec.RoomSpec`), built from the flat room
    ``items`` (part, instance id, pose) that :meth:`Simulation._add_room` makes: the same meshes, with
    UVs by planar projection (the floor's x, y; a wall's run along it and z) in texture repeats.
    The textures come from ``stream(seed, "look", "floor"|"wall")``."""
    parts = []
    replaced: set[str] = set()
    if room.floor_texture is not None:
        floor = [it for it in items if it[0].name == "floor"]
        mesh = _merge(floor)
        v = np.asarray(mesh.vertices)
        uv = v[:, :2] / period(room.floor_texture)
        tex = make_texture(room.floor_texture, room.floor_color, stream(seed, "look", "floor"))
        parts.append(("floor", VisualPart("floor", mesh, (1.0, 1.0, 1.0), "floor", roughness=0.9), floor[0][1], uv, tex))
        replaced.add("floor")
    if room.wall_texture is not None:
        walls = [it for it in items if it[0].name.startswith("wall")]
        mesh = _merge(walls)
        v = np.asarray(mesh.vertices)
        uvs = []
        for p, _, _ in walls:
            w = np.asarray(p.mesh.vertices)
            ext = w.max(axis=0) - w.min(axis=0)
            run = w[:, 1] if ext[1] > ext[0] else w[:, 0]  # along the wall
            uvs.append(np.stack([run, w[:, 2]], axis=1))
        uv = np.concatenate(uvs) / period(room.wall_texture)
        tex = make_texture(room.wall_texture, room.wall_color, stream(seed, "look", "wall"))
        parts.append(("walls", VisualPart("walls", mesh, (1.0, 1.0, 1.0), "wall", roughness=0.95), walls[0][1], uv, tex))
        replaced.update(p.name for p, _, _ in walls)
    return TexturedRoom(tuple(parts), frozenset(replaced))


def object_variation(seed: int, object_id: str, amplitude: float) -> tuple[float, float] | None:
    """(amplitude, cells per metre) of an object's material variation, or None where ``amplitude`` is 0;
    the frequency comes from ``stream(seed, "look", "object", object_id)``."""
    if amplitude <= 0:
        return None
    cells = float(stream(seed, "look", "object", object_id).uniform(*VARIATION_CELLS))
    return float(amplitude), cells


def add_lights(renderer: Renderer, lighting: Lighting, room_size: tuple[float, float], ceiling: float) -> None:
    """The lighting's lamps and window as pyrender lights (none by default).

    A lamp's ``intensity`` is its irradiance on the floor straight below (I = E h^2); the window is a
    spot light on the wall towards ``window_azimuth_deg``, 1.6 m up, aimed at the room centre 0.4 m up,
    with ``window_intensity`` its irradiance there.
    """
    import pyrender

    for i, lamp in enumerate(lighting.lamps):
        h = ceiling - lamp.drop
        color, intensity = kelvin_rgb(lamp.kelvin), float(lamp.intensity) * h * h
        if lamp.cone_deg is None:
            light = pyrender.PointLight(color=color, intensity=intensity)
        else:
            outer = math.radians(lamp.cone_deg)
            light = pyrender.SpotLight(color=color, intensity=intensity, innerConeAngle=0.5 * outer, outerConeAngle=outer)
        pose = np.eye(4)
        pose[:3, 3] = (lamp.x, lamp.y, h)  # a spot shines along -z: down
        renderer.add_light(f"lamp{i}", light, pose)
    if lighting.window_intensity > 0:
        az = math.radians(lighting.window_azimuth_deg)
        d = np.array([math.cos(az), math.sin(az)])
        half = np.asarray(room_size, dtype=np.float64) / 2.0 - 0.05
        t = min(half[0] / max(abs(d[0]), 1e-9), half[1] / max(abs(d[1]), 1e-9))
        pos = np.array([t * d[0], t * d[1], 1.6])
        aim = np.array([0.0, 0.0, 0.4]) - pos
        dist = float(np.linalg.norm(aim))
        z = -aim / dist  # pyrender lights shine along their -z
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, np.cross(z, x), z, pos
        light = pyrender.SpotLight(
            color=kelvin_rgb(lighting.window_kelvin),
            intensity=float(lighting.window_intensity) * dist * dist,
            innerConeAngle=math.radians(25.0),
            outerConeAngle=math.radians(70.0),
        )
        renderer.add_light("window", light, pose)


_LOOK_FIELDS = ("white_balance", "exposure_ev", "blur_sigma", "vignette", "rgb_noise_sigma")


def scene_profile(profile: SensorProfile, sensor) -> SensorProfile:  # noqa: ANN001  (a sim.scene.spec.SensorSpec)
    """``profile`` with the colour-camera fields the scene's sensor sets (None keeps the profile's)."""
    changes = {f: getattr(sensor, f) for f in _LOOK_FIELDS if getattr(sensor, f, None) is not None}
    return replace(profile, **changes) if changes else profile
