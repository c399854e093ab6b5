"""The rigid mannequin: an articulated, kinematic human that points at floor objects.

A scene's ``human.body: mannequin`` (the first models' person); the default person is the skinned
Anny body of :mod:`sim.body`, which keeps this module's contract (``params``, ``pose()``, :class:`HumanPose`).

Body frame: origin at the midpoint between the feet on the floor, x forward, y
left, z up; the world pose is ``T(x, y, 0) Rz(yaw)``. Torso, head and legs are
static in the body frame; each arm is a chain shoulder (3 DOF) -> elbow (flexion)
-> fixed forearm pronation -> wrist (flexion, radial/ulnar deviation) -> hand
(:mod:`sim.body.hand`). Arm segment frames have x along the bone; with the shoulder
rotation at identity the arm points straight forward, palm down.

Pointing is solved exactly: with elbow, pronation and wrist fixed the chain
shoulder -> index tip is rigid, so the shoulder rotation that puts the target on
the index line is found in closed form, up to a roll about the shoulder-target
axis, which is chosen by a naturalness cost over candidate rolls.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np
import trimesh

from pointcog.types import Ray
from sim.body.hand import Hand, HandShape, ellipsoid, loft, loft_along_x, rot_y, rot_z, tf
from sim.transforms import align, rodrigues, unit
from sim.world.parts import VisualPart, hsv_to_rgb

GESTURES: tuple[str, ...] = ("point", "point-thumb-out", "open-palm", "fist", "thumbs-up", "ok", "wave", "relaxed")
POINTING_GESTURES: tuple[str, ...] = ("point", "point-thumb-out")

Color = tuple[float, float, float]
# Skin tones from very light to very dark (sRGB); samples interpolate between neighbours.
_SKIN = np.array(
    [
        [0.96, 0.84, 0.75],
        [0.91, 0.74, 0.62],
        [0.84, 0.64, 0.50],
        [0.73, 0.52, 0.38],
        [0.58, 0.39, 0.27],
        [0.42, 0.27, 0.18],
        [0.29, 0.18, 0.12],
    ]
)
_HAIR = np.array([[0.05, 0.04, 0.04], [0.20, 0.13, 0.08], [0.42, 0.28, 0.16], [0.78, 0.64, 0.40], [0.55, 0.25, 0.12], [0.62, 0.62, 0.60]])
_TROUSERS = np.array([[0.16, 0.22, 0.36], [0.08, 0.08, 0.09], [0.58, 0.52, 0.40], [0.35, 0.36, 0.38], [0.25, 0.28, 0.20]])
_SHOES = np.array([[0.06, 0.06, 0.06], [0.85, 0.85, 0.83], [0.35, 0.22, 0.12], [0.20, 0.20, 0.25]])


def _color(c) -> Color:
    t = tuple(float(v) for v in c)
    if len(t) != 3 or not all(0.0 <= v <= 1.0 for v in t):
        raise ValueError(f"colour must be 3 sRGB values in [0, 1], got {c!r}")
    return t


@dataclass(frozen=True)
class HumanParams:
    """Body size, clothes and handedness of one simulated person."""

    height: float = 1.75
    build: float = 1.0
    skin_color: Color = (0.84, 0.64, 0.50)
    shirt_color: Color = (0.20, 0.35, 0.60)
    trousers_color: Color = (0.16, 0.22, 0.36)
    shoe_color: Color = (0.06, 0.06, 0.06)
    hair_color: Color = (0.20, 0.13, 0.08)
    stance: float = 0.25
    hand: str = "right"
    short_sleeves: bool = True

    def __post_init__(self) -> None:
        if not 1.2 <= self.height <= 2.2:
            raise ValueError(f"HumanParams.height must be in [1.2, 2.2] m, got {self.height}")
        if not 0.7 <= self.build <= 1.4:
            raise ValueError(f"HumanParams.build must be in [0.7, 1.4], got {self.build}")
        if not 0.05 <= self.stance <= 0.6:
            raise ValueError(f"HumanParams.stance must be in [0.05, 0.6] m, got {self.stance}")
        if self.hand not in ("right", "left"):
            raise ValueError(f"HumanParams.hand must be 'right' or 'left', got {self.hand!r}")
        for f in ("skin_color", "shirt_color", "trousers_color", "shoe_color", "hair_color"):
            object.__setattr__(self, f, _color(getattr(self, f)))

    @classmethod
    def sample(cls, rng: np.random.Generator, **overrides) -> HumanParams:
        """A random adult: height 1.55-1.95 m, build 0.85-1.2, skin tones light to dark.

        Every field is drawn (in a fixed order) before ``overrides`` replace some,
        so fixing one field never changes the others.
        """
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise TypeError(f"HumanParams has no field(s) {sorted(unknown)}")

        def mix(palette: np.ndarray) -> Color:
            t = rng.uniform(0, len(palette) - 1)
            i = min(int(t), len(palette) - 2)
            return tuple(np.clip(palette[i] + (t - i) * (palette[i + 1] - palette[i]), 0, 1).tolist())

        height = float(np.clip(rng.normal(1.72, 0.09), 1.55, 1.95))
        build = float(rng.uniform(0.85, 1.2))
        skin = mix(_SKIN)
        hsv_h, hsv_s, hsv_v = rng.uniform(0, 1), rng.uniform(0.1, 0.8), rng.uniform(0.25, 0.95)
        shirt = hsv_to_rgb(hsv_h, hsv_s, hsv_v)
        trousers = tuple(np.clip(_TROUSERS[rng.integers(len(_TROUSERS))] * rng.uniform(0.85, 1.15), 0, 1).tolist())
        shoes = tuple(_SHOES[rng.integers(len(_SHOES))].tolist())
        hair = tuple(np.clip(_HAIR[rng.integers(len(_HAIR))] * rng.uniform(0.85, 1.15), 0, 1).tolist())
        stance = float(rng.uniform(0.15, 0.40))
        hand = "right" if rng.uniform() < 0.8 else "left"
        short = bool(rng.uniform() < 0.6)
        p = cls(height, build, skin, shirt, trousers, shoes, hair, stance, hand, short)
        return replace(p, **overrides) if overrides else p


@dataclass(frozen=True)
class HumanPart:
    """One rigid mesh of the human; ``side`` is "right"/"left" for limb parts, None for the trunk."""

    part: VisualPart
    side: str | None = None
    segment: str = ""


@dataclass(frozen=True)
class HumanPose:
    """World poses of all parts plus the ground truth of the gesture."""

    transforms: dict[str, np.ndarray]
    keypoints: dict[str, np.ndarray]
    index_direction: np.ndarray
    ray: Ray | None
    # the gesturing hand's surface points (world frame), or what computes them on first use (a skinned body)
    hand_source: np.ndarray | Callable[[], np.ndarray] = field(repr=False, compare=False)
    # a skinned body's posed meshes (world frame), built on first use: the sampler poses people for its
    # visibility tests and never renders most of them; None for rigid parts
    mesh_source: Callable[[], tuple[VisualPart, ...]] | None = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def hand_points(self) -> np.ndarray:
        """The gesturing hand's surface points (world frame)."""
        return self.hand_source() if callable(self.hand_source) else self.hand_source

    @functools.cached_property
    def meshes(self) -> tuple[VisualPart, ...]:
        """The posed meshes (empty for rigid parts)."""
        return () if self.mesh_source is None else tuple(self.mesh_source())


@dataclass(frozen=True)
class _ArmSpec:
    """A non-pointing arm pose: upper-arm direction, flexion-plane hint, elbow, palm direction, wrist."""

    upper: tuple[float, float, float]  # y component is multiplied by the lateral sign
    hint: tuple[float, float, float]
    elbow_deg: float
    palm: tuple[float, float, float]  # desired palm normal; y is multiplied by the *medial* sign
    wrist_deg: tuple[float, float] = (0.0, 0.0)


_ARMS = {
    "relaxed": _ArmSpec((0.03, 0.10, -1.0), (1, 0, 0), 12.0, (0.0, 1.0, 0.0), (8.0, 0.0)),
    "open-palm": _ArmSpec((0.55, 0.15, -0.80), (0, 0, 1), 100.0, (1.0, 0.0, 0.0), (-50.0, 0.0)),
    "wave": _ArmSpec((0.15, 0.80, -0.55), (0, 0, 1), 125.0, (1.0, 0.0, 0.0), (-10.0, 0.0)),
    "fist": _ArmSpec((0.15, 0.12, -1.0), (1, 0, 0), 85.0, (0.0, 1.0, -0.6)),
    "thumbs-up": _ArmSpec((0.15, 0.12, -1.0), (1, 0, 0), 85.0, (0.0, 1.0, 0.0)),
    "ok": _ArmSpec((0.15, 0.15, -1.0), (1, 0, 0), 100.0, (0.5, 1.0, 0.0)),
}
_HAND_PARTS = ("palm",) + tuple(f"{f}_{i}" for f in ("index", "middle", "ring", "little", "thumb") for i in (1, 2, 3))


class Human:
    """A person made of smooth limbs; meshes are built once, :meth:`pose` only moves them."""

    def __init__(self, params: HumanParams) -> None:
        self.params = p = params
        H, g = p.height, p.build
        self.k = k = H / 1.75
        self.gesture_side = p.hand
        # Joint positions in the body frame.
        self.hip_z, self.knee_z, self.ankle_z = 0.505 * H, 0.285 * H, 0.039 * H
        self.shoulder = {s: np.array([0.0, sy * 0.175 * k * g**0.5, 0.80 * H]) for s, sy in (("right", -1), ("left", 1))}
        self.upper_len, self.fore_len = 0.186 * H, 0.146 * H
        self.head_center = np.array([0.0, 0.0, H - 0.124 * k])
        self.neck_pivot = np.array([0.0, 0.0, 0.87 * H])
        self.hands = {"right": Hand(+1, k**0.5), "left": Hand(-1, k**0.5)}
        self._static: dict[str, np.ndarray] = {}
        parts: list[HumanPart] = []

        def add(name, mesh, color, side=None, segment="", instance="human", T=None):
            parts.append(HumanPart(VisualPart(name, mesh, color, instance), side, segment))
            if T is not None:
                self._static[name] = T

        skin, shirt = p.skin_color, p.shirt_color
        add("pelvis", self._pelvis_mesh(), p.trousers_color, segment="pelvis", T=np.eye(4))
        add("torso", self._torso_mesh(), shirt, segment="torso", T=np.eye(4))
        add("neck", loft(*self._neck_profile()), skin, segment="neck", T=np.eye(4))
        self._head_parts = ("head", "hair", "nose")
        add("head", ellipsoid(0.100 * k, 0.078 * k, 0.115 * k, n=20, rings=12), skin, segment="head")
        hair = ellipsoid(0.103 * k, 0.083 * k, 0.112 * k, n=20, rings=12)
        hair.apply_translation([-0.013 * k, 0.0, 0.012 * k])
        add("hair", hair, p.hair_color, segment="head")
        nose = ellipsoid(0.016 * k, 0.010 * k, 0.022 * k, n=10, rings=6)
        nose.apply_translation([0.093 * k, 0.0, -0.012 * k])
        add("nose", nose, skin, segment="head")
        for side, sy in (("right", -1.0), ("left", 1.0)):
            hip = np.array([0.0, sy * 0.085 * k * g, self.hip_z])
            ankle = np.array([0.0, sy * p.stance / 2, self.ankle_z])
            knee = hip + (ankle - hip) * (self.hip_z - self.knee_z) / (self.hip_z - self.ankle_z)
            for name, a, b, prof in (("thigh", hip, knee, self._thigh_profile()), ("shin", knee, ankle, self._shin_profile())):
                d = unit(b - a)
                R = align(np.array([1.0, 0, 0]), d)
                add(f"{side}_{name}", loft_along_x(*prof), p.trousers_color, side, name, T=tf(R, a))
            add(f"{side}_foot", self._foot_mesh(), p.shoe_color, side, "foot", T=tf(None, (0.0, ankle[1], 0.0)))
            inst = "hand" if side == p.hand else "other_hand"
            add(f"{side}_upper_arm", loft_along_x(*self._upper_arm_profile()), shirt, side, "upper_arm")
            add(f"{side}_forearm", loft_along_x(*self._forearm_profile()), skin if p.short_sleeves else shirt, side, "forearm")
            for hp in _HAND_PARTS:
                add(f"{side}_{hp}", self.hands[side].meshes[hp], skin, side, "hand", inst)
        self.parts: tuple[HumanPart, ...] = tuple(parts)
        self._mesh = {hp.part.name: hp.part.mesh for hp in parts}
        trunk = [self._mesh[n].vertices @ T[:3, :3].T + T[:3, 3] for n, T in self._static.items()]
        self.footprint_radius: float = float(np.max(np.linalg.norm(np.vstack(trunk)[:, :2], axis=1))) + 0.02

    # ----- meshes -------------------------------------------------------------------------------
    def _pelvis_mesh(self) -> trimesh.Trimesh:
        H, w = self.params.height, self.k * self.params.build
        z = np.array([0.455, 0.47, 0.50, 0.55, 0.60, 0.615]) * H
        a = np.array([0, 0.085, 0.105, 0.102, 0.098, 0]) * w
        b = np.array([0, 0.13, 0.175, 0.165, 0.152, 0]) * w
        return loft(z, a, b, cx=np.full(6, -0.005 * w), n=24)

    def _torso_mesh(self) -> trimesh.Trimesh:
        H, w = self.params.height, self.k * self.params.build
        z = np.array([0.555, 0.56, 0.62, 0.70, 0.76, 0.80, 0.825, 0.838, 0.842]) * H
        a = np.array([0, 0.098, 0.097, 0.108, 0.113, 0.100, 0.075, 0.045, 0]) * w
        b = np.array([0, 0.152, 0.146, 0.162, 0.172, 0.180, 0.165, 0.09, 0]) * w
        cx = np.array([0, 0, 0.003, 0.012, 0.015, 0.008, 0, 0, 0]) * w
        return loft(z, a, b, cx=cx, n=28)

    def _neck_profile(self):
        H, w = self.params.height, self.k * self.params.build**0.5
        z = np.array([0.80, 0.81, 0.85, 0.885, 0.89]) * H
        r = np.array([0, 0.064, 0.060, 0.057, 0]) * w
        return z, r, r, np.array([0, 0, 0.004, 0.01, 0.01]) * w, None, 14

    def _thigh_profile(self):
        L, w = self.hip_z - self.knee_z, self.k * self.params.build
        z = np.array([-0.06, -0.045, 0.0, 0.3, 0.7, 1.0, 1.08]) * L
        z[0], z[1] = -0.06 * self.k, -0.045 * self.k
        z[-1] = L + 0.03 * self.k
        r = np.array([0, 0.065, 0.082, 0.078, 0.063, 0.053, 0]) * w
        return z, r, r * 1.02, None, None, 16

    def _shin_profile(self):
        L, w = self.knee_z - self.ankle_z, self.k * self.params.build
        z = np.array([-0.03, -0.02, 0.0, 0.3, 0.7, 1.0, 1.0]) * L
        z[0], z[1], z[-1] = -0.03 * self.k, -0.02 * self.k, L + 0.02 * self.k
        r = np.array([0, 0.048, 0.052, 0.056, 0.040, 0.032, 0]) * w
        return z, r, r, None, None, 16

    def _foot_mesh(self) -> trimesh.Trimesh:
        k = self.k
        x = np.array([-0.075, -0.07, -0.05, 0.0, 0.07, 0.14, 0.185, 0.20]) * k
        half_w = np.array([0, 0.030, 0.038, 0.040, 0.046, 0.047, 0.035, 0]) * k
        half_h = np.array([0, 0.045, 0.052, 0.055, 0.038, 0.030, 0.022, 0]) * k
        m = loft(x, half_h, half_w, cx=half_h, n=14)  # cx = half height: the sole lies on z = 0
        R = np.array([[0.0, 0, 1], [0, 1, 0], [1, 0, 0]])  # swap x and z (a reflection) ...
        m = trimesh.Trimesh(m.vertices @ R.T, m.faces[:, ::-1], process=False)  # ... so flip the winding
        return m

    def _upper_arm_profile(self):
        L, w = self.upper_len, self.k * self.params.build
        z = np.array([-0.055, -0.045, 0.0, 0.3, 0.7, 1.0, 1.0]) * L
        z[0], z[1], z[-1] = -0.055 * self.k, -0.045 * self.k, L + 0.035 * self.k
        a = np.array([0, 0.044, 0.052, 0.047, 0.041, 0.037, 0]) * w
        return z, a, a * 1.04, None, None, 14

    def _forearm_profile(self):
        L, w = self.fore_len, self.k * self.params.build**0.7
        z = np.array([-0.035, -0.025, 0.0, 0.25, 0.6, 0.9, 1.0, 1.0]) * L
        z[0], z[1], z[-1] = -0.035 * self.k, -0.025 * self.k, L + 0.022 * self.k
        a = np.array([0, 0.033, 0.037, 0.038, 0.030, 0.020, 0.0165, 0]) * w  # thickness (palm normal)
        b = np.array([0, 0.036, 0.040, 0.042, 0.034, 0.029, 0.029, 0]) * w  # width (thumb side)
        return z, a, b, None, None, 14

    # ----- kinematics ---------------------------------------------------------------------------
    def triangles(self) -> int:
        """Total triangle count of all parts."""
        return int(sum(len(hp.part.mesh.faces) for hp in self.parts))

    def _chain(
        self,
        side: str,
        elbow: float,
        pron: float,
        wrist: tuple[float, float],
        shape: HandShape,
        fk: tuple[dict[str, np.ndarray], dict[str, np.ndarray]] | None = None,
        frames: bool = True,
    ):
        """Arm chain with the shoulder rotation at identity: frames relative to the upper-arm frame.

        ``fk``: ``self.hands[side].fk(shape)`` where the caller has it already (it does not depend on
        the arm angles); ``frames=False`` skips the part frames (None is returned for them)."""
        s = 1.0 if side == "right" else -1.0
        Tf = tf(rot_y(-elbow), (self.upper_len, 0, 0)) @ tf(
            np.array([[1.0, 0, 0], [0, math.cos(pron), -math.sin(pron)], [0, math.sin(pron), math.cos(pron)]])
        )
        Th = Tf @ tf(rot_y(wrist[0]) @ rot_z(s * wrist[1]), (self.fore_len, 0, 0))
        poses, pts = self.hands[side].fk(shape) if fk is None else fk
        part_frames: dict[str, np.ndarray] | None = None
        if frames:
            part_frames = {"upper_arm": np.eye(4), "forearm": Tf}
            part_frames.update({hp: Th @ poses[hp] for hp in _HAND_PARTS})
        P = {n: Th[:3, :3] @ v + Th[:3, 3] for n, v in pts.items() if not n.endswith("_dir")}
        P["index_dir"] = Th[:3, :3] @ pts["index_dir"]
        P["palm_normal"] = -Th[:3, 2]
        P["thumb_side"] = s * Th[:3, 1]
        P["elbow"], P["wrist"] = Tf[:3, 3].copy(), Th[:3, 3].copy()
        return part_frames, P

    def _solve_point(self, side: str, target_b: np.ndarray, elbow: float, wrist, shape: HandShape, fk=None):
        """Shoulder rotation (3x3, body frame) and pronation that put ``target_b`` on the index line."""
        if fk is None:
            fk = self.hands[side].fk(shape)
        S = self.shoulder[side]
        D = target_b - S
        dist, d = float(np.linalg.norm(D)), unit(D)
        lat = np.array([0.0, -1.0 if side == "right" else 1.0, 0.0])
        rolls = np.radians(np.arange(0.0, 360.0, 4.0))
        best: tuple[float, np.ndarray | None, float | None] = (np.inf, None, None)
        H = self.params.height
        w = self.k * self.params.build
        roll = rodrigues(d, rolls)  # (K,3,3), the same for every pronation
        down = unit(np.array([0.0, 0, -1]) - 0.7 * lat)
        g0 = np.array([0.0, 0, -1]) + 0.6 * lat
        f = np.linspace(0, 1, 8)[None, :, None]
        for pron_deg in (0.0, 20.0, 40.0, 60.0, 80.0):
            pron = math.radians(pron_deg) * (1.0 if side == "right" else -1.0)
            _, P = self._chain(side, elbow, pron, wrist, shape, fk, frames=False)
            p0, a = P["index_tip"], P["index_dir"]
            pa = float(p0 @ a)
            disc = pa * pa - float(p0 @ p0) + dist * dist
            t = -pa + math.sqrt(max(disc, 0.0))
            R0 = align(unit(p0 + t * a), d)
            Rs = roll @ R0  # (K,3,3)
            E, W, F = (Rs @ P[n] for n in ("elbow", "wrist", "index_tip"))
            N, Th = Rs @ P["palm_normal"], Rs @ P["thumb_side"]
            u = unit(W)
            v = E - (E * u).sum(1, keepdims=True) * u
            g = unit(g0 - (u @ g0)[:, None] * u)
            cost = -(v * g).sum(1) / (np.linalg.norm(v, axis=1) + 1e-3)
            cost -= N @ down
            cost -= 0.4 * (Th @ [0.0, 0, 1])
            cost += 0.2 * abs(pron_deg - 30.0) / 90.0
            # Forearm and hand must stay out of the torso (an elliptic cylinder around the trunk).
            seg = np.concatenate([E[:, None] + f * (W - E)[:, None], W[:, None] + f * (F - W)[:, None]], 1) + S
            inside = 1 - (seg[..., 0] / (0.13 * w)) ** 2 - (seg[..., 1] / (0.20 * w)) ** 2
            inside = np.where((seg[..., 2] > 0.45 * H) & (seg[..., 2] < 0.86 * H), np.clip(inside, 0, None), 0)
            cost += 10 * inside.sum(1)
            j = int(np.argmin(cost))
            if cost[j] < best[0] - 1e-12:
                best = (float(cost[j]), Rs[j], pron)
        return best[1], best[2]

    def _spec_rotation(self, side: str, spec: _ArmSpec, shape: HandShape):
        """Shoulder rotation and pronation of a non-pointing arm pose."""
        ls = -1.0 if side == "right" else 1.0
        u = unit(np.array([spec.upper[0], spec.upper[1] * ls, spec.upper[2]]))
        h = np.asarray(spec.hint, dtype=np.float64)
        zu = unit(h - (h @ u) * u)
        Rs = np.stack([u, np.cross(zu, u), zu], 1)
        want = unit(np.array([spec.palm[0], -ls * spec.palm[1], spec.palm[2]]))
        prons = np.radians(np.arange(-180.0, 180.0, 5.0))
        elbow, wrist = math.radians(spec.elbow_deg), tuple(math.radians(v) for v in spec.wrist_deg)
        # The palm normal of _chain(side, elbow, pron, wrist, shape) for every pronation at once:
        # -(rot_y(-elbow) @ rot_x(pron) @ rot_y(wrist[0]) @ rot_z(s * wrist[1]))[:, 2].
        s = 1.0 if side == "right" else -1.0
        c, sn = np.cos(prons), np.sin(prons)
        Rx = np.zeros((len(prons), 3, 3))
        Rx[:, 0, 0] = 1.0
        Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c, -sn, sn, c
        z = (rot_y(wrist[0]) @ rot_z(s * wrist[1]))[:, 2]
        palm_normal = -(rot_y(-elbow) @ (Rx @ z)[..., None])[..., 0]  # (K, 3)
        score = (palm_normal @ Rs.T) @ want
        return Rs, float(prons[int(np.argmax(score))]), elbow, wrist

    def pose(
        self,
        x: float,
        y: float,
        yaw: float,
        gesture: str,
        target: np.ndarray | None = None,
        wrist_deviation_deg: tuple[float, float] = (0.0, 0.0),
        elbow_flex_deg: float = 10.0,
        rng: np.random.Generator | None = None,
    ) -> HumanPose:
        """Place the person at (x, y) facing ``yaw`` and make ``gesture`` with the gesturing hand."""
        if gesture not in GESTURES:
            raise ValueError(f"unknown gesture {gesture!r}; expected one of {GESTURES}")
        pointing = gesture in POINTING_GESTURES
        if pointing and target is None:
            raise ValueError(f"gesture {gesture!r} needs a target point to aim at")
        Wb = tf(rot_z(yaw), (x, y, 0.0))
        tgt_b = None if target is None else np.linalg.solve(Wb, np.append(np.asarray(target, float).reshape(3), 1.0))[:3]
        out = {n: Wb @ T for n, T in self._static.items()}
        # Head: look at the target (within neck limits), else straight ahead.
        yaw_h, pitch = 0.0, 0.0
        if tgt_b is not None:
            dv = tgt_b - self.head_center
            yaw_h = float(np.clip(math.atan2(dv[1], dv[0]), -1.1, 1.1))
            pitch = float(np.clip(math.atan2(dv[2], math.hypot(dv[0], dv[1])), -0.8, 0.4))
        Rh = rot_z(yaw_h) @ rot_y(-pitch)
        Th = tf(None, self.neck_pivot) @ tf(Rh) @ tf(None, self.head_center - self.neck_pivot)
        for n in self._head_parts:
            out[n] = Wb @ Th
        kp_b: dict[str, np.ndarray] = {
            "head": Th[:3, 3].copy(),
            "eye": (Th @ [0.085 * self.k, 0, 0.01 * self.k, 1])[:3],
            "neck": np.array([0.0, 0, 0.83 * self.params.height]),
            "pelvis": np.array([0.0, 0, self.hip_z]),
        }
        ray = None
        for side in ("right", "left"):
            active = side == self.params.hand
            g = gesture if active else "relaxed"
            shape = self.hands[side].shapes[g].jittered(rng)
            fk = self.hands[side].fk(shape)
            if active and pointing:
                elbow = math.radians(elbow_flex_deg)
                wrist = (math.radians(wrist_deviation_deg[0]), math.radians(wrist_deviation_deg[1]))
                assert tgt_b is not None  # a pointing gesture without a target was refused above
                Rs, pron = self._solve_point(side, tgt_b, elbow, wrist, shape, fk)
            else:
                Rs, pron, elbow, wrist = self._spec_rotation(side, _ARMS[g], shape)
            frames, P = self._chain(side, elbow, pron, wrist, shape, fk)
            Ts = Wb @ tf(Rs, self.shoulder[side])
            for n, T in frames.items():
                out[f"{side}_{n}"] = Ts @ T
            pw = {n: Ts[:3, :3] @ v + Ts[:3, 3] for n, v in P.items()}
            if active:
                idx_dir = Ts[:3, :3] @ P["index_dir"]
                kp = {
                    "shoulder": Ts[:3, 3].copy(),
                    "elbow": pw["elbow"],
                    "wrist": pw["wrist"],
                    "index_tip": pw["index_tip"],
                    "index_base": pw["index_base"],
                    "palm_center": pw["palm_center"],
                }
                if pointing:
                    ray = Ray(kp["index_tip"], idx_dir)
            else:
                kp_other = pw["wrist"]
        keypoints = {n: (Wb[:3, :3] @ v + Wb[:3, 3]) for n, v in kp_b.items()}
        keypoints.update(kp)
        keypoints["other_wrist"] = kp_other
        hp = [
            self._mesh[f"{self.params.hand}_{n}"].vertices @ out[f"{self.params.hand}_{n}"][:3, :3].T
            + out[f"{self.params.hand}_{n}"][:3, 3]
            for n in _HAND_PARTS
        ]
        return HumanPose(out, keypoints, idx_dir / np.linalg.norm(idx_dir), ray, np.vstack(hp))
