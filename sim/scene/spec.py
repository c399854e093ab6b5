"""Scene files: YAML descriptions of a robot, a person, floor objects, light and sensor.

A scene is validated when it is built (from a file or a dict): every wrong key,
wrong type, NaN, out-of-range value, unknown class or gesture, missing target
and overlap is collected and reported together, each naming the file, the field
and what is wrong, so that one edit fixes them all. See ``scenes/demo.yaml`` for
a commented example of every field.
"""

from __future__ import annotations

import math
import re
import reprlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from pointcog.files import MiB, read_limited
from pointcog.types import MAX_BYSTANDERS, OBJECT_ID_BASE
from sim.errors import SimError
from sim.sensor.render import Lamp, Lighting

SCHEMA_VERSION = 1
ROBOT_RADIUS = 0.177  # Kobuki base, m
HUMAN_RADIUS = 0.30  # footprint of a standing adult, m
CLEARANCE = 0.05  # minimum free gap between footprints, m
MAX_OBJECTS = 256 - OBJECT_ID_BASE  # objects and distractors: their instance ids are OBJECT_ID_BASE + k, 8 bits
MAX_LAMPS = 3  # ceiling lamps a scene may have (pyrender takes 4 spot lights; the window is one)
MAX_SCENE_BYTES = 1 * MiB  # a scene file (the shipped ones are under 4 kB)
MAX_YAML_NODES = 20_000  # YAML nodes after alias expansion (an alias bomb expands to billions)
MAX_YAML_DEPTH = 40  # nesting of YAML collections (a scene needs 4)

_REPR = reprlib.Repr()
_REPR.maxstring, _REPR.maxother, _REPR.maxlong, _REPR.maxlevel = 80, 80, 40, 3


SHOW_MAX = 120  # characters of a value shown in a message


def _show(value: Any) -> str:
    """A value for an error message: its repr, cut short (a message never formats an unbounded value)."""
    text = _REPR.repr(value)
    return text if len(text) <= SHOW_MAX else text[: SHOW_MAX - 3] + "..."


@dataclass(frozen=True)
class Problem:
    file: str
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}: {self.field}: {self.message}"


class SceneError(SimError, ValueError):
    """A scene is malformed; ``problems`` lists every (file, field, message)."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


@dataclass(frozen=True)
class SensorSpec:
    """The sensor: a profile (sim.sensor.kinect.PROFILES) and, where set, the colour camera's look in place
    of the profile's (None keeps it)."""

    profile: str = "kinect"
    width: int = 640
    height: int = 480
    odometry_noise: bool = False
    white_balance: tuple[float, float, float] | None = None
    exposure_ev: float | None = None
    blur_sigma: float | None = None
    vignette: float | None = None
    rgb_noise_sigma: float | None = None


@dataclass(frozen=True)
class RoomSpec:
    """The room. ``floor_texture``/``wall_texture`` (sim.sensor.textures kinds; None = flat colour) pattern the
    surfaces around their colours; ``object_variation`` (0 = none) mottles the objects' materials."""

    size: tuple[float, float] = (10.0, 10.0)
    floor_color: tuple[float, float, float] = (0.55, 0.5, 0.45)
    wall_color: tuple[float, float, float] = (0.85, 0.84, 0.8)
    floor_texture: str | None = None
    wall_texture: str | None = None
    object_variation: float = 0.0


#: Fields added for the realistic look and the skinned body, written out only where they differ from
#: these defaults, so scenes without them keep their exact dicts (and the truth files and manifests their bytes).
_ADDED_DEFAULTS: dict[str, dict[str, Any]] = {
    "sensor": {"white_balance": None, "exposure_ev": None, "blur_sigma": None, "vignette": None, "rgb_noise_sigma": None},
    "room": {"floor_texture": None, "wall_texture": None, "object_variation": 0.0},
    "lighting": {
        "shadows": False,
        "sun_kelvin": None,
        "window_intensity": 0.0,
        "window_azimuth_deg": 0.0,
        "window_kelvin": 6500.0,
        "lamps": (),
    },
    "human": {"body": "anny"},
}


@dataclass(frozen=True)
class RobotSpec:
    x: float = 0.0
    y: float = 0.0
    yaw_deg: float = 0.0
    camera_pitch_deg: float = 0.0


BODIES = ("mannequin", "anny")


@dataclass(frozen=True)
class HumanSpec:
    """The person. Fields left None are drawn from the scene seed."""

    x: float
    y: float
    gesture: str
    target: str | None = None
    yaw_deg: float | None = None  # None: face the target (or the robot when there is none)
    hand: str | None = None
    wrist_deviation_deg: tuple[float, float] = (0.0, 0.0)
    elbow_flex_deg: float = 10.0
    height: float | None = None
    build: float | None = None
    skin_color: tuple[float, float, float] | None = None
    shirt_color: tuple[float, float, float] | None = None
    trousers_color: tuple[float, float, float] | None = None
    body: str = "anny"  # "anny" (the skinned, dressed Anny body) or "mannequin" (the rigid parts of the first models)


@dataclass(frozen=True)
class ObjectSpec:
    id: str
    class_name: str
    x: float
    y: float
    yaw_deg: float = 0.0
    scale: float = 1.0
    color: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Scene:
    seed: int
    human: HumanSpec
    objects: tuple[ObjectSpec, ...]
    robot: RobotSpec = RobotSpec()
    sensor: SensorSpec = SensorSpec()
    lighting: Lighting = Lighting()
    room: RoomSpec = RoomSpec()
    name: str = "scene"
    source: str = "<dict>"  # where it was read from (not written out)
    # other people, who do not gesture to the robot (never pointing, no target); each draws its body and
    # looks from its own seed (sim.body.posing.bystander_seed)
    bystanders: tuple[HumanSpec, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    def object(self, object_id: str) -> ObjectSpec:
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(f"{self.source}: no object with id {_show(object_id)}")

    def to_dict(self) -> dict[str, Any]:
        """A plain dict that :func:`parse_scene` reads back to an equal scene."""

        def clean(d: dict[str, Any], section: str = "") -> dict[str, Any]:
            defaults = _ADDED_DEFAULTS.get(section, {})
            return {
                k: ([clean(x) if isinstance(x, dict) else x for x in v] if isinstance(v, tuple) else v)
                for k, v in d.items()
                if v is not None and not (k in defaults and v == defaults[k])
            }

        objects = []
        for o in self.objects:
            d = clean(asdict(o))
            d["class"] = d.pop("class_name")
            objects.append(d)
        out = {
            "version": SCHEMA_VERSION,
            "name": self.name,
            "seed": self.seed,
            "sensor": clean(asdict(self.sensor), "sensor"),
            "lighting": clean(asdict(self.lighting), "lighting"),
            "room": clean(asdict(self.room), "room"),
            "robot": clean(asdict(self.robot)),
            "human": clean(asdict(self.human), "human"),
            "objects": objects,
        }
        if self.bystanders:  # written only where there are some: one-person scenes keep their dicts
            out["bystanders"] = [clean(asdict(b), "human") for b in self.bystanders]
        return out

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)


# --------------------------------------------------------------------------- loading


class _TooLarge(yaml.YAMLError):
    """The YAML document expands past MAX_YAML_NODES, nests past MAX_YAML_DEPTH, or refers to itself."""


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _check_expansion(root: yaml.Node) -> None:
    """Raise _TooLarge unless the node graph, aliases expanded, stays within the limits (iterative:
    a deep document must not exhaust the stack here)."""
    size: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, finished = stack.pop()
        key = id(node)
        if finished:
            on_path.discard(key)
            size[key] = min(MAX_YAML_NODES + 1, 1 + sum(size[id(c)] for c in _children(node)))
            if size[key] > MAX_YAML_NODES:
                raise _TooLarge(
                    f"the document expands to more than {MAX_YAML_NODES} values (anchors and aliases "
                    "repeat what they name); write the scene out without nested aliases"
                )
            continue
        if key in size:
            continue
        if key in on_path:
            raise _TooLarge("an alias refers to the collection that contains it (a recursive anchor)")
        if depth > MAX_YAML_DEPTH:
            raise _TooLarge(f"collections are nested more than {MAX_YAML_DEPTH} deep (a scene needs 4)")
        on_path.add(key)
        stack.append((node, depth, True))
        stack.extend((c, depth + 1, False) for c in _children(node) if id(c) not in size)


#: YAML 1.1's implicit int and float without base 60 ("1:30" would read as 90): such a value stays a string.
_NO_BASE60 = {
    "tag:yaml.org,2002:int": re.compile(r"^(?:[-+]?0b[0-1_]+|[-+]?0[0-7_]+|[-+]?(?:0|[1-9][0-9_]*)|[-+]?0x[0-9a-fA-F_]+)$"),
    "tag:yaml.org,2002:float": re.compile(
        r"^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+][0-9]+)?|\.[0-9_]+(?:[eE][-+][0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
    ),
}


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys instead of silently keeping the last, bounds alias
    expansion and nesting (:func:`_check_expansion`) and reads no base-60 numbers."""

    yaml_implicit_resolvers = {
        ch: [(tag, _NO_BASE60.get(tag, rx)) for tag, rx in lst] for ch, lst in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def get_single_node(self) -> yaml.Node | None:
        node = super().get_single_node()
        if node is not None:
            _check_expansion(node)
        return node


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":  # "<<: *base": merged keys may be overridden
            continue
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"a mapping key must be a plain value (a name), got a {type(key).__name__}", key_node.start_mark
            ) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {_show(key)}", key_node.start_mark)
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file; raises SceneError naming the file and fields."""
    path = Path(path)
    source = str(path)
    try:
        text = read_limited(path, MAX_SCENE_BYTES).decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise SceneError([Problem(source, "<file>", f"cannot read: {reason}")]) from exc
    return loads_scene(text, source)


def loads_scene(text: str, source: str = "<text>") -> Scene:
    """A scene from the text of a scene file (``source`` names it in errors and is its default name)."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except _TooLarge as exc:
        raise SceneError([Problem(source, "<yaml>", str(exc))]) from None
    except yaml.YAMLError as exc:
        raise SceneError([Problem(source, "<yaml>", f"not valid YAML: {str(exc)[:500]}".replace("\n", " "))]) from exc
    except RecursionError:
        raise SceneError([Problem(source, "<yaml>", "collections are nested too deeply (a scene needs 4)")]) from None
    except (ValueError, IndexError, TypeError, OverflowError, AttributeError) as exc:  # a tag it cannot build: `!!float seed`
        raise SceneError([Problem(source, "<yaml>", f"a tagged value cannot be read as its tag says: {_show(str(exc))}")]) from None
    return parse_scene(data, source=source)


def save_scene(scene: Scene, path: str | Path) -> None:
    Path(path).write_text(scene.to_yaml(), encoding="utf-8")


class _Reader:
    """Typed field access that records problems instead of stopping at the first."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.problems: list[Problem] = []

    def fail(self, path: str, message: str) -> None:
        self.problems.append(Problem(self.source, path, message))

    def mapping(self, value: Any, path: str, allowed: tuple[str, ...]) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(path, f"must be a mapping, got {type(value).__name__}")
            return {}
        for key in value:
            if key not in allowed:
                name = key if isinstance(key, str) and _is_text(key) and len(key) <= 80 else _show(key)
                self.fail(f"{path}.{name}" if path else str(name), f"unknown field (allowed: {', '.join(allowed)})")
        return value

    def _present(self, d: dict, key: str, full: str, default: Any) -> bool:
        """Whether ``key`` was given; records "is required" when it was not and there is no default."""
        if key in d and d[key] is not None:
            return True
        if default is ...:
            self.fail(full, "is required")
        return False

    def number(self, d: dict, key: str, path: str, lo: float, hi: float, default: Any = ..., integer: bool = False) -> Any:
        full = f"{path}.{key}" if path else key
        fallback = None if default is ... else default
        if not self._present(d, key, full, default):
            return fallback
        v = d[key]
        kind = "an integer" if integer else "a number"
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            self.fail(full, f"must be {kind}, got {_show(v)}")
        elif isinstance(v, float) and not math.isfinite(v):
            self.fail(full, f"must be finite, got {_show(v)}")
        elif not lo <= v <= hi:
            self.fail(full, f"{_show(v)} is out of range [{lo}, {hi}]")
        else:
            return int(v) if integer else float(v)
        return fallback

    def choice(self, d: dict, key: str, path: str, choices: tuple[str, ...] | None, default: Any = ...) -> Any:
        full = f"{path}.{key}" if path else key
        fallback = None if default is ... else default
        if not self._present(d, key, full, default):
            return fallback
        v = d[key]
        if not isinstance(v, str):
            self.fail(full, f"must be a string, got {_show(v)}")
        elif not _is_text(v):
            self.fail(full, f"must be printable Unicode text (no lone surrogates or control characters), got {_show(v)}")
        elif choices is not None and v not in choices:
            self.fail(full, f"unknown value {_show(v)} (choose one of: {', '.join(choices)})")
        else:
            return v
        return fallback

    def boolean(self, d: dict, key: str, path: str, default: bool) -> bool:
        if key not in d:
            return default
        if not isinstance(d[key], bool):
            self.fail(f"{path}.{key}", f"must be true or false, got {_show(d[key])}")
            return default
        return d[key]

    def vector(self, d: dict, key: str, path: str, n: int, lo: float, hi: float, default: Any = None) -> Any:
        full = f"{path}.{key}"
        if key not in d or d[key] is None:
            return default
        v = d[key]
        if not isinstance(v, (list, tuple)) or len(v) != n:
            self.fail(full, f"must be a list of {n} numbers, got {_show(v)}")
            return default
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                self.fail(f"{full}[{i}]", f"must be a number, got {_show(x)}")
                return default
            if isinstance(x, float) and not math.isfinite(x):
                self.fail(f"{full}[{i}]", f"must be finite, got {_show(x)}")
                return default
            if not lo <= x <= hi:
                self.fail(f"{full}[{i}]", f"{_show(x)} is out of range [{lo}, {hi}]")
                return default
            out.append(float(x))
        return tuple(out)


def _distractor_classes() -> tuple[str, ...]:
    """The clutter classes (sim.world.distractors): placed in scenes, never pointed at or learned."""
    from sim.world import objects

    return objects.DISTRACTORS


def _known_classes() -> tuple[tuple[str, ...], Any, Any]:
    from sim.world import objects

    return objects.CLASSES + objects.DISTRACTORS, objects.max_footprint_radius, objects.PYBULLET_PREFIX


def _is_text(s: str) -> bool:
    """Printable text that can be written out as UTF-8 (no lone surrogates, no control characters)."""
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return s.isprintable()


def _pybullet_object_problem(urdf: str) -> str:
    from sim.world import objects

    return objects.pybullet_object_problem(urdf)


def _pybullet_data_exists(urdf: str) -> bool:
    """Whether ``urdf`` names a .urdf file inside pybullet_data (not a path that leaves it)."""
    import pybullet_data

    root = Path(pybullet_data.getDataPath()).resolve()
    try:
        path = (root / urdf).resolve()
        return path.suffix == ".urdf" and path.is_relative_to(root) and path.is_file()
    except (OSError, ValueError):  # a NUL byte, a loop of links
        return False


def parse_scene(data: Any, source: str = "<dict>") -> Scene:
    """Validate a scene given as a dict (as YAML loads it); raises SceneError naming every problem found."""
    r = _Reader(source)
    top = r.mapping(data, "", ("version", "name", "seed", "sensor", "lighting", "room", "robot", "human", "objects", "bystanders"))
    if data is not None and not isinstance(data, dict):
        raise SceneError(r.problems)
    r.number(top, "version", "", 1, SCHEMA_VERSION, default=SCHEMA_VERSION, integer=True)
    name = r.choice(top, "name", "", None, default=Path(source).stem if source != "<dict>" else "scene")
    seed = r.number(top, "seed", "", 0, 2**63 - 1, integer=True)
    sensor = _parse_sensor(r, top.get("sensor"))
    room = _parse_room(r, top.get("room"))
    half = (room.size[0] / 2.0, room.size[1] / 2.0)
    lighting = _parse_lighting(r, top.get("lighting"), half)
    robot = _parse_robot(r, top.get("robot"), half)
    classes, max_radius, prefix = _known_classes()
    objects, ids = _parse_objects(r, top.get("objects", []), half, classes, prefix)
    human = _parse_human(r, top.get("human"), half, objects, ids)
    bystanders = _parse_bystanders(r, top.get("bystanders"), half, len(objects))
    _check_layout(r, robot, human, objects, room, max_radius, classes, bystanders)
    if r.problems:
        raise SceneError(r.problems)
    return Scene(
        seed=seed,
        human=human,
        objects=tuple(objects),
        robot=robot,
        sensor=sensor,
        lighting=lighting,
        room=room,
        name=name,
        source=source,
        bystanders=tuple(bystanders),
    )


def _parse_sensor(r: _Reader, raw: Any) -> SensorSpec:
    from sim.sensor.kinect import PROFILES

    s = r.mapping(raw, "sensor", tuple(SensorSpec.__dataclass_fields__))
    return SensorSpec(
        profile=r.choice(s, "profile", "sensor", tuple(PROFILES), default="kinect"),
        width=r.number(s, "width", "sensor", 32, 1920, default=640, integer=True),
        height=r.number(s, "height", "sensor", 24, 1440, default=480, integer=True),
        odometry_noise=r.boolean(s, "odometry_noise", "sensor", False),
        white_balance=r.vector(s, "white_balance", "sensor", 3, 0.25, 4.0),
        exposure_ev=r.number(s, "exposure_ev", "sensor", -3.0, 3.0, default=None),
        blur_sigma=r.number(s, "blur_sigma", "sensor", 0.0, 3.0, default=None),
        vignette=r.number(s, "vignette", "sensor", 0.0, 0.9, default=None),
        rgb_noise_sigma=r.number(s, "rgb_noise_sigma", "sensor", 0.0, 20.0, default=None),
    )


def _parse_room(r: _Reader, raw: Any) -> RoomSpec:
    from sim.sensor.textures import FLOOR_TEXTURES, WALL_TEXTURES

    rm = r.mapping(raw, "room", tuple(RoomSpec.__dataclass_fields__))
    return RoomSpec(
        size=r.vector(rm, "size", "room", 2, 3.0, 40.0, default=RoomSpec.size),
        floor_color=r.vector(rm, "floor_color", "room", 3, 0.0, 1.0, default=RoomSpec.floor_color),
        wall_color=r.vector(rm, "wall_color", "room", 3, 0.0, 1.0, default=RoomSpec.wall_color),
        floor_texture=r.choice(rm, "floor_texture", "room", FLOOR_TEXTURES, default=None),
        wall_texture=r.choice(rm, "wall_texture", "room", WALL_TEXTURES, default=None),
        object_variation=r.number(rm, "object_variation", "room", 0.0, 0.5, default=0.0),
    )


def _parse_lamps(r: _Reader, raw_lamps: Any, half: tuple[float, float]) -> tuple[Lamp, ...]:
    """``lighting.lamps``: at most MAX_LAMPS, each inside the room."""
    raw_lamps = raw_lamps or []
    if not isinstance(raw_lamps, list):
        r.fail("lighting.lamps", f"must be a list of lamps, got {type(raw_lamps).__name__}")
        return ()
    if len(raw_lamps) > MAX_LAMPS:
        r.fail("lighting.lamps", f"at most {MAX_LAMPS} lamps, got {len(raw_lamps)}")
        return ()
    lamps = []
    for i, raw in enumerate(raw_lamps):
        path = f"lighting.lamps[{i}]"
        lp = r.mapping(raw, path, tuple(Lamp.__dataclass_fields__))
        if not isinstance(raw, dict):
            continue
        lamp = Lamp(
            x=r.number(lp, "x", path, -half[0], half[0]),
            y=r.number(lp, "y", path, -half[1], half[1]),
            intensity=r.number(lp, "intensity", path, 0.0, 20.0, default=Lamp.intensity),
            kelvin=r.number(lp, "kelvin", path, 1500.0, 12000.0, default=Lamp.kelvin),
            cone_deg=r.number(lp, "cone_deg", path, 5.0, 85.0, default=None),
            drop=r.number(lp, "drop", path, 0.0, 1.5, default=Lamp.drop),
        )
        if lamp.x is not None and lamp.y is not None:
            lamps.append(lamp)
    return tuple(lamps)


def _parse_lighting(r: _Reader, raw: Any, half: tuple[float, float]) -> Lighting:
    lt = r.mapping(raw, "lighting", tuple(Lighting.__dataclass_fields__))
    lamps = _parse_lamps(r, lt.get("lamps"), half)
    return Lighting(
        ambient=r.number(lt, "ambient", "lighting", 0.0, 2.0, default=Lighting.ambient),
        sun_intensity=r.number(lt, "sun_intensity", "lighting", 0.0, 20.0, default=Lighting.sun_intensity),
        sun_azimuth_deg=r.number(lt, "sun_azimuth_deg", "lighting", -360.0, 360.0, default=Lighting.sun_azimuth_deg),
        sun_elevation_deg=r.number(lt, "sun_elevation_deg", "lighting", 5.0, 90.0, default=Lighting.sun_elevation_deg),
        shadows=r.boolean(lt, "shadows", "lighting", False),
        sun_kelvin=r.number(lt, "sun_kelvin", "lighting", 1500.0, 12000.0, default=None),
        window_intensity=r.number(lt, "window_intensity", "lighting", 0.0, 20.0, default=Lighting.window_intensity),
        window_azimuth_deg=r.number(lt, "window_azimuth_deg", "lighting", -360.0, 360.0, default=Lighting.window_azimuth_deg),
        window_kelvin=r.number(lt, "window_kelvin", "lighting", 1500.0, 12000.0, default=Lighting.window_kelvin),
        lamps=lamps,
    )


def _parse_robot(r: _Reader, raw: Any, half: tuple[float, float]) -> RobotSpec:
    rb = r.mapping(raw, "robot", ("x", "y", "yaw_deg", "camera_pitch_deg"))
    return RobotSpec(
        x=r.number(rb, "x", "robot", -half[0], half[0], default=0.0),
        y=r.number(rb, "y", "robot", -half[1], half[1], default=0.0),
        yaw_deg=r.number(rb, "yaw_deg", "robot", -360.0, 360.0, default=0.0),
        camera_pitch_deg=r.number(rb, "camera_pitch_deg", "robot", -30.0, 30.0, default=0.0),
    )


def _parse_objects(
    r: _Reader, raw_objects: Any, half: tuple[float, float], classes: tuple[str, ...], prefix: str
) -> tuple[list[ObjectSpec], set[str]]:
    """``objects``: each with a unique id and a known class, at most MAX_OBJECTS; with the ids given."""
    if raw_objects is None:
        raw_objects = []
    if not isinstance(raw_objects, list):
        r.fail("objects", f"must be a list of objects, got {type(raw_objects).__name__}")
        raw_objects = []
    objects: list[ObjectSpec] = []
    seen_ids: set[str] = set()
    for i, raw in enumerate(raw_objects):
        path = f"objects[{i}]"
        o = r.mapping(raw, path, ("id", "class", "x", "y", "yaw_deg", "scale", "color"))
        if not isinstance(raw, dict):
            continue
        oid = r.choice(o, "id", path, None)
        if oid is not None:
            if oid in seen_ids:
                r.fail(f"{path}.id", f"duplicate object id {_show(oid)}")
            seen_ids.add(oid)
        cls = _object_class(r, r.choice(o, "class", path, None), path, classes, prefix)
        objects.append(
            ObjectSpec(
                id=oid if oid is not None else f"<objects[{i}]>",
                class_name=cls if cls is not None else "",
                x=r.number(o, "x", path, -half[0], half[0]),
                y=r.number(o, "y", path, -half[1], half[1]),
                yaw_deg=r.number(o, "yaw_deg", path, -360.0, 360.0, default=0.0),
                scale=r.number(o, "scale", path, 0.3, 3.0, default=1.0),
                color=r.vector(o, "color", path, 3, 0.0, 1.0),
            )
        )
    if len(objects) > MAX_OBJECTS:
        r.fail(
            "objects",
            f"{len(objects)} objects; at most {MAX_OBJECTS} fit the instance mask (object ids {OBJECT_ID_BASE}-255 of its 8 bits)",
        )
    return objects, seen_ids


def _object_class(r: _Reader, cls: str | None, path: str, classes: tuple[str, ...], prefix: str) -> str | None:
    """An object's class: one of ``classes`` or a URDF inside pybullet_data (``prefix`` + path); None when unknown."""
    if cls is None or cls in classes:
        return cls
    if not cls.startswith(prefix):
        r.fail(f"{path}.class", f"unknown class {_show(cls)} (known: {', '.join(classes)}, or {prefix}<urdf in pybullet_data>)")
        return None
    problem = (
        ""
        if _pybullet_data_exists(cls[len(prefix) :])
        else f"no file {_show(cls[len(prefix) :])} in pybullet_data (give a .urdf path inside it)"
    )
    problem = problem or _pybullet_object_problem(cls[len(prefix) :])
    if problem:
        r.fail(f"{path}.class", problem)
        return None
    return cls


def _parse_human(r: _Reader, hm_raw: Any, half: tuple[float, float], objects: list[ObjectSpec], seen_ids: set[str]) -> HumanSpec:
    """``human``: required; a pointing gesture needs a target among the objects, never a distractor."""
    from sim.body.mannequin import GESTURES, POINTING_GESTURES

    hm = r.mapping(hm_raw, "human", tuple(f.name for f in HumanSpec.__dataclass_fields__.values()))
    if hm_raw is None:
        r.fail("human", "is required")
    gesture = r.choice(hm, "gesture", "human", GESTURES, default="point")
    target = r.choice(hm, "target", "human", None, default=None)
    if target is not None and target not in seen_ids:
        r.fail("human.target", f"no object with id {_show(target)} (ids: {_show(sorted(seen_ids))[1:-1] or 'none'})")
    distractor = next((o.class_name for o in objects if o.id == target and o.class_name in _distractor_classes()), None)
    if target is not None and distractor is not None:
        r.fail(
            "human.target",
            f"{_show(target)} is a distractor ({distractor}): distractors are clutter that is never "
            "pointed at or learned; point at an object of a learnable class",
        )
    if gesture in POINTING_GESTURES and target is None and hm_raw is not None:
        r.fail("human.target", f"is required for the pointing gesture {_show(gesture)}")
    return HumanSpec(gesture=gesture, target=target, **_person_fields(r, hm, "human", half, 0.0 if hm_raw is None else ...))


def _person_fields(r: _Reader, d: dict, path: str, half: tuple[float, float], xy_default: Any) -> dict[str, Any]:
    """A person's fields but the gesture and the target (``human``'s and each bystander's), read in this order."""
    return {
        "x": r.number(d, "x", path, -half[0], half[0], default=xy_default),
        "y": r.number(d, "y", path, -half[1], half[1], default=xy_default),
        "yaw_deg": r.number(d, "yaw_deg", path, -360.0, 360.0, default=None),
        "hand": r.choice(d, "hand", path, ("right", "left"), default=None),
        "wrist_deviation_deg": r.vector(d, "wrist_deviation_deg", path, 2, -45.0, 45.0, default=(0.0, 0.0)),
        "elbow_flex_deg": r.number(d, "elbow_flex_deg", path, 0.0, 120.0, default=10.0),
        "height": r.number(d, "height", path, 1.4, 2.1, default=None),
        "build": r.number(d, "build", path, 0.75, 1.35, default=None),
        "skin_color": r.vector(d, "skin_color", path, 3, 0.0, 1.0),
        "shirt_color": r.vector(d, "shirt_color", path, 3, 0.0, 1.0),
        "trousers_color": r.vector(d, "trousers_color", path, 3, 0.0, 1.0),
        "body": r.choice(d, "body", path, BODIES, default="anny"),
    }


def _parse_bystanders(r: _Reader, raw: Any, half: tuple[float, float], n_objects: int) -> list[HumanSpec]:
    """``bystanders``: at most MAX_BYSTANDERS people (fewer with many objects: they share the mask's ids),
    each like ``human`` but never pointing and without a target; ``gesture`` defaults to "relaxed"."""
    from sim.body.mannequin import GESTURES, POINTING_GESTURES

    if raw is None:
        return []
    if not isinstance(raw, list):
        r.fail("bystanders", f"must be a list of people, got {type(raw).__name__}")
        return []
    room_for = min(MAX_BYSTANDERS, (256 - OBJECT_ID_BASE - n_objects) // 3)
    if len(raw) > room_for:
        r.fail(
            "bystanders",
            f"{len(raw)} bystanders; at most {room_for} fit beside {n_objects} objects (each takes 3 of the instance mask's 8-bit ids, "
            f"at most {MAX_BYSTANDERS})",
        )
    fields = tuple(f for f in HumanSpec.__dataclass_fields__ if f != "target")
    out: list[HumanSpec] = []
    for i, item in enumerate(raw):
        path = f"bystanders[{i}]"
        if isinstance(item, dict) and "target" in item:
            r.fail(f"{path}.target", "bystanders do not point and have no target (the scene's human is the one who points)")
            item = {k: v for k, v in item.items() if k != "target"}
        b = r.mapping(item, path, fields)
        if not isinstance(item, dict):
            if item is None:
                r.fail(path, "must be a mapping, got None")
            continue
        gesture = r.choice(b, "gesture", path, GESTURES, default="relaxed") or "relaxed"
        if gesture in POINTING_GESTURES:
            others = ", ".join(g for g in GESTURES if g not in POINTING_GESTURES)
            r.fail(f"{path}.gesture", f"bystanders do not point: {_show(gesture)}; choose one of {others}")
        out.append(HumanSpec(gesture=gesture, **_person_fields(r, b, path, half, ...)))
    return out


def _check_layout(
    r: _Reader,
    robot: RobotSpec,
    human: HumanSpec,
    objects: list[ObjectSpec],
    room: RoomSpec,
    max_radius: Any,
    classes: tuple[str, ...],
    bystanders: list[HumanSpec] | tuple[HumanSpec, ...] = (),
) -> None:
    """Footprints must not overlap each other or leave the room."""
    discs: list[tuple[str, str, float, float, float]] = []  # (field, label, x, y, radius)
    if robot.x is not None and robot.y is not None:
        discs.append(("robot", "the robot", robot.x, robot.y, ROBOT_RADIUS))
    if human.x is not None and human.y is not None:
        discs.append(("human", "the human", human.x, human.y, HUMAN_RADIUS))
    for i, person in enumerate(bystanders):
        if person.x is not None and person.y is not None:
            discs.append((f"bystanders[{i}]", f"bystander {i}", person.x, person.y, HUMAN_RADIUS))
    for i, o in enumerate(objects):
        if o.x is None or o.y is None or not o.class_name:
            continue
        radius = max_radius(o.class_name, o.scale)  # classes and pybullet_data meshes (checked before)
        discs.append((f"objects[{i}]", f"object {_show(o.id)}", o.x, o.y, radius))
    hx, hy = room.size[0] / 2.0, room.size[1] / 2.0
    for fld, label, x, y, rad in discs:
        if abs(x) + rad > hx or abs(y) + rad > hy:
            r.fail(
                fld, f"{label} at ({x:.2f}, {y:.2f}) with radius {rad:.2f} m reaches outside the {room.size[0]:g} x {room.size[1]:g} m room"
            )
    for a in range(len(discs)):
        for b in range(a + 1, len(discs)):
            fa, la, xa, ya, ra = discs[a]
            fb, lb, xb, yb, rb = discs[b]
            gap = math.hypot(xa - xb, ya - yb) - ra - rb
            if gap < CLEARANCE:
                r.fail(
                    fb,
                    f"{lb} overlaps {la}: footprints {ra:.2f} m and {rb:.2f} m, centres "
                    f"{math.hypot(xa - xb, ya - yb):.2f} m apart (need a {CLEARANCE:.2f} m gap)",
                )
