"""The skinned person: an Anny body, dressed, posed for a gesture and aimed at a target.

Same contract as :class:`sim.body.mannequin.Human` (``params``, ``footprint_radius``,
``pose()`` giving a :class:`sim.body.mannequin.HumanPose` with the same keypoints and
ray), but the pose carries the posed meshes themselves (``HumanPose.meshes``,
world frame, coloured per vertex) instead of rigid part transforms.

Body frame: origin between the feet on the floor, x forward, y left, z up; the
world pose is ``T(x, y, 0) Rz(yaw)``. Pointing is solved exactly as for the
mannequin: with elbow, pronation, wrist and fingers fixed the chain from the
shoulder to the index tip is rigid, so the shoulder rotation that puts the
target on the index's distal axis is found in closed form, up to a roll about
the shoulder-target line chosen by a naturalness cost.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import trimesh

from pointcog.types import Ray
from sim.body.appearance import Appearance, Dressed, dress
from sim.body.articulation import HAND_SHAPES, UP, Skeleton, _frozen, cross3, rotation
from sim.body.mannequin import GESTURES, POINTING_GESTURES, HumanPose
from sim.body.rig import BodyRig, Phenotype, RestBody, load_rig
from sim.sensor.render import vertex_normals
from sim.transforms import align, rodrigues, unit
from sim.world.parts import VisualPart

#: The arm joints that :meth:`AnnyHuman._arm_at_rest_like` sets (``{side}``: R or L).
_ARM_JOINTS = ("upperarm01.{side}", "lowerarm01.{side}", "lowerarm02.{side}", "wrist.{side}")
#: Anny's frame (z up, facing -y, left +x) to the body frame (x forward, y left, z up).
ANNY_TO_BODY = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_HEAD_CENTRE = np.array([0.0, 0.005, 0.09])  # the skull's centre from the head bone's head, Anny frame


@dataclass(frozen=True)
class BodyParams:
    """One skinned person: body shape, looks, handedness, stance."""

    phenotype: Phenotype = Phenotype()
    appearance: Appearance = Appearance()
    hand: str = "right"
    stance: float = 0.25  # distance between the ankles (m)
    weight_shift: float = 0.0  # hips moved sideways (m, + to the person's left)
    topology: str = "anny"

    def __post_init__(self) -> None:
        if self.hand not in ("right", "left"):
            raise ValueError(f"BodyParams.hand must be 'right' or 'left', got {self.hand!r}")
        if not 0.05 <= self.stance <= 0.6:
            raise ValueError(f"BodyParams.stance must be in [0.05, 0.6] m, got {self.stance}")
        if not -0.06 <= self.weight_shift <= 0.06:
            raise ValueError(f"BodyParams.weight_shift must be in [-0.06, 0.06] m, got {self.weight_shift}")

    @property
    def height(self) -> float:
        """Stature (m), top of the head to the soles, of the phenotype's rest shape."""
        return stature(load_rig(self.topology), self.phenotype)

    @property
    def build(self) -> float:
        """Girth relative to an average build (the mannequin's 'build'): from weight and muscle."""
        return 0.85 + 0.35 * self.phenotype.weight + 0.1 * self.phenotype.muscle

    @classmethod
    def sample(cls, rng: np.random.Generator, **overrides) -> BodyParams:
        """A random adult; every field is drawn in a fixed order before ``overrides`` replace some."""
        gender = float(rng.uniform())
        ph = Phenotype(
            gender=gender,
            age=float(rng.uniform(2 / 3, 0.95)),
            muscle=float(rng.beta(2, 2)),
            weight=float(rng.beta(2, 2.2)),
            proportions=float(rng.uniform(0.2, 0.8)),
        )
        # stature from adult distributions (cm: men 176 +- 7.5, women 163 +- 7, mixed by the gender value)
        mean, sd = 1.76 + (1.63 - 1.76) * gender, 0.075 - 0.005 * gender
        metres = float(np.clip(rng.normal(mean, sd), 1.52, 1.98))
        rig = load_rig()
        lo, hi = stature(rig, replace(ph, height=0.0)), stature(rig, replace(ph, height=1.0))
        ph = phenotype_for_stature(rig, ph, float(np.clip(metres, lo, hi)))
        look = Appearance.sample(rng)
        hand = "right" if rng.uniform() < 0.8 else "left"
        stance = float(rng.uniform(0.15, 0.40))
        shift = float(rng.uniform(-0.04, 0.04))
        p = cls(ph, look, hand, stance, shift)
        return replace(p, **overrides) if overrides else p


@functools.lru_cache(maxsize=4)
def _extreme_vertices(rig: BodyRig) -> tuple[int, int]:
    """(top of the head, lowest sole) vertex indices at Anny's default rest shape."""
    v = rig.rest(Phenotype()).vertices
    return int(np.argmax(v[:, 2])), int(np.argmin(v[:, 2]))


@functools.lru_cache(maxsize=256)
def stature(rig: BodyRig, ph: Phenotype) -> float:
    top, sole = _extreme_vertices(rig)
    pts = rig.rest_points(ph, np.array([top, sole]))
    return float(pts[0, 2] - pts[1, 2])


def _reaches(rig: BodyRig, ph: Phenotype, metres: float) -> bool:
    return stature(rig, replace(ph, height=0.0)) - 1e-4 <= metres <= stature(rig, replace(ph, height=1.0)) + 1e-4


def phenotype_for_stature(rig: BodyRig, ph: Phenotype, metres: float, free_gender: bool = False) -> Phenotype:
    """``ph`` with its height parameter solved (bisection, :func:`_bisect_height`) so that the stature is ``metres``. With
    ``free_gender`` (the gender was drawn, not fixed), a stature out of this body's reach moves the gender
    the least step (of 1/32) towards female for a short stature or male for a tall one that reaches it."""
    if not _reaches(rig, ph, metres) and free_gender:
        toward = 1.0 if metres < stature(rig, replace(ph, height=0.0)) else 0.0
        for g in np.linspace(ph.gender, toward, 33)[1:]:
            if _reaches(rig, replace(ph, gender=float(g)), metres):
                ph = replace(ph, gender=round(float(g), 9))
                break
    if not _reaches(rig, ph, metres):
        lo, hi = stature(rig, replace(ph, height=0.0)), stature(rig, replace(ph, height=1.0))
        raise ValueError(f"height {metres} m is out of reach for this body: {lo:.3f}-{hi:.3f} m")
    return replace(ph, height=round(_bisect_height(rig, ph, metres), 9))


#: Half-width (in the height parameter) of the window around the predicted root where the bisection still
#: evaluates the stature: far wider than the rounding of a stature (about 1e-15 m, 0.3 m per unit height).
_SURE = 1e-11


def _bisect_height(rig: BodyRig, ph: Phenotype, metres: float) -> float:
    """The 40-step bisection of the height parameter for ``metres``, its midpoints' comparisons decided
    without a stature where they lie more than :data:`_SURE` from the root predicted by a line through the
    statures at heights 0 and 1 (the stature is affine in the height: Anny has two height anchors), once
    the statures either side of that window confirm the prediction; the same steps, so the same result, as
    evaluating every midpoint (which it falls back to where the check fails)."""
    lo, hi = stature(rig, replace(ph, height=0.0)), stature(rig, replace(ph, height=1.0))
    r = (metres - lo) / (hi - lo) if hi > lo else 0.5
    confirmed = stature(rig, replace(ph, height=max(r - _SURE, 0.0))) < metres <= stature(rig, replace(ph, height=min(r + _SURE, 1.0)))
    a, b = 0.0, 1.0
    for _ in range(40):
        m = (a + b) / 2
        if confirmed and abs(m - r) > _SURE:
            below = m < r
        else:
            below = stature(rig, replace(ph, height=m)) < metres
        if below:
            a = m
        else:
            b = m
    return (a + b) / 2


@dataclass(frozen=True)
class _Topology:
    """What a rig's mesh gives every person alike (read-only arrays): each hand's faces and vertices, the
    vertices off the arms, the feet's vertices, and per gesturing side the instance groups of
    :meth:`AnnyHuman._meshes` as (instance, vertices used, faces renumbered over them)."""

    hand_faces: dict[str, np.ndarray]
    hand_vertices: dict[str, np.ndarray]
    not_arm: np.ndarray
    foot_vertices: np.ndarray
    groups: dict[str, tuple[tuple[str, np.ndarray, np.ndarray], ...]]


@functools.lru_cache(maxsize=4)
def _topology(rig: BodyRig) -> _Topology:
    names = rig.region_names
    face_region = rig.face_region
    assert face_region is not None  # the shipped rigs carry Anny's segmentation (region_names above)
    hand_faces = {s: _frozen(face_region == names.index(f"hand.{s}")) for s in ("R", "L")}
    hand_vertices = {s: _frozen(np.unique(rig.faces[hand_faces[s]])) for s in ("R", "L")}
    arms = np.isin(
        rig.dominant_bone,
        [rig.bone_index[b] for b in rig.bone_labels if b.startswith(("upperarm", "lowerarm", "wrist", "finger", "metacarpal"))],
    )
    feet = np.isin(face_region, [names.index("foot.L"), names.index("foot.R")])
    groups = {}
    for side, other in (("R", "L"), ("L", "R")):
        sel = (("hand", hand_faces[side]), ("other_hand", hand_faces[other]), ("human", ~(hand_faces[side] | hand_faces[other])))
        out = []
        for instance, faces_of in sel:
            used, inverse = np.unique(rig.faces[faces_of], return_inverse=True)
            out.append((instance, _frozen(used), _frozen(inverse.reshape(-1, 3))))
        groups[side] = tuple(out)
    return _Topology(hand_faces, hand_vertices, _frozen(~arms), _frozen(np.unique(rig.faces[feet])), groups)


@dataclass(frozen=True)
class _Chain:
    """The gesturing arm's rigid chain (shoulder rotation at identity), relative to the shoulder head."""

    elbow: np.ndarray
    wrist: np.ndarray
    tip: np.ndarray
    direction: np.ndarray
    palm_normal: np.ndarray
    thumb_side: np.ndarray


class AnnyHuman:
    """A dressed Anny body; :meth:`pose` skins it for one gesture and place."""

    def __init__(self, params: BodyParams) -> None:
        self.params = params
        self.rig = rig = load_rig(params.topology)
        self.rest: RestBody = rig.rest(params.phenotype)
        self.skeleton = Skeleton(rig, self.rest)
        self.gesture_side = params.hand
        self.k = params.height / 1.75
        self.dressed: Dressed = dress(rig, self.rest, params.appearance)
        offsets = self.dressed.offsets
        # the rest normals only where a garment or hair stands off the body (all those vertices' faces, in
        # their order: the same normals there); elsewhere the offset is zero and any normal adds nothing
        normals = vertex_normals(self.rest.vertices, rig.faces[(offsets != 0)[rig.faces].any(axis=1)])
        self._clothed = RestBody(self.rest.vertices + normals * offsets[:, None], self.rest.heads, self.rest.orientations)
        self._side = {"right": "R", "left": "L"}
        self._topology = topo = _topology(rig)
        self._hand_faces = topo.hand_faces
        self._distal = {}  # per side: the index's distal axis at rest and how far along it the fingertip reaches
        for s in ("R", "L"):
            origin, axis = self.skeleton.distal_axis(s)
            self._distal[s] = (axis, float((self.rest.vertices[self.skeleton.tip_vertex[s]] - origin) @ axis))
        xy = self.rest.vertices[topo.not_arm, :2] - self.rest.heads[0, :2]
        # the trunk's reach (arms hang inside it or move around it) plus the stance beyond the rest legs
        self.footprint_radius: float = float(np.linalg.norm(xy, axis=1).max()) + 0.03
        self._sole_drop = float(self._clothed.vertices[topo.foot_vertices, 2].min())  # lowest sole point, rest frame z
        # What a pose computes that does not change between poses of this person (the sampler poses one
        # person several times a scene): the legs, the arms' rest-like poses, the shoulder's position.
        self._leg_pose: tuple[np.ndarray, np.ndarray, tuple[tuple[int, np.ndarray], ...]] | None = None
        self._arm_poses: dict[tuple[str, str, bytes], tuple[tuple[int, np.ndarray], ...]] = {}
        self._shoulders: dict[tuple[str, bytes, bytes], np.ndarray] = {}
        self._chain_inputs = {s: self._bones_above(f"finger2-3.{s}", exclude=_ARM_JOINTS, side=s) for s in ("R", "L")}
        self._shoulder_inputs = {s: self._bones_above(f"upperarm01.{s}", exclude=(), side=s, inclusive=False) for s in ("R", "L")}
        self._upper_inputs = {s: self._bones_above(f"lowerarm01.{s}", exclude=(), side=s, inclusive=False) for s in ("R", "L")}
        self._forearm = {
            s: [int(b) for b in np.setdiff1d(self._bones_above(f"finger2-3.{s}", exclude=(), side=s), self._upper_inputs[s])]
            for s in ("R", "L")
        }
        self._upper_arms: dict[tuple[str, bytes, bytes], tuple[np.ndarray, np.ndarray]] = {}

    def _bones_above(self, bone: str, exclude: tuple[str, ...], side: str, inclusive: bool = True) -> np.ndarray:
        """Indices of ``bone`` (unless not ``inclusive``) and its ancestors, less the joints named in ``exclude``
        (``{side}`` filled in): the local rotations a chain position depends on."""
        rig = self.rig
        skip = {rig.bone_index[name.format(side=side)] for name in exclude}
        i = rig.bone_index[bone]
        out = [i] if inclusive else []
        while i > 0:
            i = int(rig.bone_parents[i])
            out.append(i)
        return np.array(sorted(set(out) - skip), dtype=np.int64)

    # ----- placing ------------------------------------------------------------------------------
    def _legs(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stance and weight shift: sets the leg joints in ``L`` (a fresh :meth:`Skeleton.identity`) and
        returns (root translation, 4x4 Anny -> body transform), both read-only; worked out once per person."""
        if self._leg_pose is None:
            work = self.skeleton.identity()
            shift, A = self._solve_legs(work)
            legs = [self.skeleton.idx[f"{b}.{s}"] for s in ("R", "L") for b in ("upperleg01", "foot")]
            self._leg_pose = (_frozen(shift), _frozen(A), tuple((b, _frozen(work[b].copy())) for b in legs))
        shift, A, rows = self._leg_pose
        for b, R in rows:
            L[b] = R
        return shift, A

    def _solve_legs(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_legs` worked out on ``L``."""
        sk = self.skeleton
        shift = np.array([self.params.weight_shift, 0.0, 0.0])
        ankles = {s: sk.head(f"foot.{s}") for s in ("R", "L")}
        centre = (ankles["R"] + ankles["L"]) / 2
        for s, sign in (("R", -1.0), ("L", 1.0)):
            target = np.array([centre[0] + sign * self.params.stance / 2, ankles[s][1], ankles[s][2]])
            sk.leg_rotations(L, s, target, shift)
        _, heads = self.rig.forward_kinematics(self.rest, L, shift)
        posed_ankles = heads[[sk.idx["foot.R"], sk.idx["foot.L"]]]
        mid = posed_ankles.mean(axis=0)
        rest_ankle_z = float(np.mean([ankles["R"][2], ankles["L"][2]]))
        floor_z = self._sole_drop + float(posed_ankles[:, 2].min()) - rest_ankle_z
        A = np.eye(4)
        A[:3, :3] = ANNY_TO_BODY
        A[:3, 3] = -ANNY_TO_BODY @ np.array([mid[0], mid[1], floor_z])
        return shift, A

    # ----- the gesturing arm --------------------------------------------------------------------
    def _chain(self, L: np.ndarray, side: str, shift: np.ndarray) -> _Chain:
        """:meth:`_chain_of` from the posed arm alone: the bones down to the upper arm as :meth:`_upper_arm`
        keeps them, then the forearm to the index's distal phalanx composed one bone at a time with the
        products :meth:`BodyRig.forward_kinematics` applies to each depth level (on one-bone batches)."""
        G, heads = self._upper_arm(L, side, shift)
        rest_heads, parents = self.rest.heads, self.rig.bone_parents
        for b in self._forearm[side]:
            p = int(parents[b])
            Gp = G[p][None]
            G[b] = (Gp @ L[b][None])[0]
            heads[b] = (heads[p][None] + np.einsum("bij,bj->bi", Gp, (rest_heads[b] - rest_heads[p])[None]))[0]
        return self._chain_of(G, heads, side)

    def _upper_arm(self, L: np.ndarray, side: str, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (G, posed heads) of :meth:`BodyRig.forward_kinematics`, valid for the root to the upper
        arm (the forearm's ancestors): kept per the joints and the root translation those depend on."""
        key = (side, L[self._upper_inputs[side]].tobytes(), shift.tobytes())
        got = self._upper_arms.get(key)
        if got is None:
            got = self._upper_arms[key] = self.rig.forward_kinematics(self.rest, L, shift)
        return got[0].copy(), got[1].copy()

    def _chain_of(self, G: np.ndarray, heads: np.ndarray, side: str) -> _Chain:
        """The chain from posed rotations and heads (:meth:`BodyRig.forward_kinematics`)."""
        sk = self.skeleton
        i = sk.idx
        S = heads[i[f"upperarm01.{side}"]]
        d_axis, extent = self._distal[side]
        b = i[f"finger2-3.{side}"]
        tip = heads[b] + G[b] @ (d_axis * extent)
        w = i[f"wrist.{side}"]
        return _Chain(
            heads[i[f"lowerarm01.{side}"]] - S, heads[w] - S, tip - S, G[b] @ d_axis, G[w] @ sk.palm_normal(side), G[w] @ sk.radial(side)
        )

    def _solve_point(self, L: np.ndarray, side: str, target: np.ndarray, elbow: float, wrist, shift) -> np.ndarray:
        """Shoulder rotation (Anny frame) putting ``target`` on the index's distal axis; sets the arm joints in L."""
        sk = self.skeleton
        S = self._shoulder(L, side, shift)
        D = target - S
        dist, d = float(np.linalg.norm(D)), unit(D)
        lat = np.array([-1.0 if side == "R" else 1.0, 0.0, 0.0])
        roll = rodrigues(d, np.radians(np.arange(0.0, 360.0, 4.0)))
        down = unit(np.array([0.0, 0, -1]) - 0.7 * lat)
        g0 = np.array([0.0, 0, -1]) + 0.6 * lat
        f = np.linspace(0, 1, 8)[None, :, None]
        w = self.params.build * self.k
        hip_z, shoulder_z = sk.head("upperleg01.R")[2] + 0.05, sk.head("neck01")[2]
        best: tuple[float, np.ndarray | None, float] = (np.inf, None, 0.0)
        for pron_deg in (-40.0, -20.0, 0.0, 20.0, 40.0, 60.0, 80.0):
            pron = math.radians(pron_deg)
            sk.arm_rotations(L, side, elbow, pron, wrist)
            c = self._chain(L, side, shift)
            p0, a = c.tip, c.direction
            pa = float(p0 @ a)
            t = -pa + math.sqrt(max(pa * pa - float(p0 @ p0) + dist * dist, 0.0))
            Rs = roll @ align(unit(p0 + t * a), d)
            E, W, F = (Rs @ v for v in (c.elbow, c.wrist, c.tip))
            N, Th = Rs @ c.palm_normal, Rs @ c.thumb_side
            u = unit(W)
            v = E - (E * u).sum(1, keepdims=True) * u
            g = unit(g0 - (u @ g0)[:, None] * u)
            cost = -(v * g).sum(1) / (np.linalg.norm(v, axis=1) + 1e-3)
            cost -= N @ down
            cost -= 0.4 * (Th @ UP)
            cost += 0.2 * abs(pron_deg - 20.0) / 90.0
            seg = np.concatenate([E[:, None] + f * (W - E)[:, None], W[:, None] + f * (F - W)[:, None]], 1) + S
            inside = 1 - (seg[..., 0] / (0.19 * w)) ** 2 - ((seg[..., 1] - 0.01) / (0.13 * w)) ** 2
            inside = np.where((seg[..., 2] > hip_z) & (seg[..., 2] < shoulder_z), np.clip(inside, 0, None), 0)
            cost += 10 * inside.sum(1)
            j = int(np.argmin(cost))
            if cost[j] < best[0] - 1e-12:
                best = (float(cost[j]), Rs[j], pron)
        sk.arm_rotations(L, side, elbow, best[2], wrist)
        assert best[1] is not None  # the costs are finite: the first pronation's best roll is taken
        return best[1]

    def _shoulder(self, L: np.ndarray, side: str, shift: np.ndarray) -> np.ndarray:
        """The posed shoulder head (Anny frame): from the joints above it and the root translation, kept per those."""
        key = (side, L[self._shoulder_inputs[side]].tobytes(), shift.tobytes())
        S = self._shoulders.get(key)
        if S is None:
            S = self._shoulders[key] = _frozen(self.rig.forward_kinematics(self.rest, L, shift)[1][self.skeleton.idx[f"upperarm01.{side}"]])
        return S

    def _arm_at_rest_like(self, L: np.ndarray, side: str, gesture: str) -> None:
        """Non-pointing arms: the arm lowered along the body (relaxed) or raised for the hand gestures; kept per
        (side, gesture, the joints the arm's chain hangs from and ends in: trunk, shoulder, hand)."""
        key = (side, gesture, L[self._chain_inputs[side]].tobytes())
        rows = self._arm_poses.get(key)
        if rows is None:
            work = L.copy()
            self._solve_arm_at_rest_like(work, side, gesture)
            joints = [self.skeleton.idx[name.format(side=side)] for name in _ARM_JOINTS]
            rows = self._arm_poses[key] = tuple((b, _frozen(work[b].copy())) for b in joints)
        for b, R in rows:
            L[b] = R

    def _solve_arm_at_rest_like(self, L: np.ndarray, side: str, gesture: str) -> None:
        """:meth:`_arm_at_rest_like` worked out on ``L``."""
        sk = self.skeleton
        lat = np.array([-1.0 if side == "R" else 1.0, 0.0, 0.0])
        fwd = np.array([0.0, -1.0, 0.0])
        spec = {  # upper-arm direction, elbow flexion (deg), forearm pronation (deg), wrist flexion
            "relaxed": (unit(0.12 * lat - UP + 0.05 * fwd), 12.0, 10.0, 5.0),
            "open-palm": (unit(0.35 * lat - 0.8 * UP + 0.5 * fwd), 105.0, -70.0, -45.0),
            "wave": (unit(0.8 * lat - 0.5 * UP + 0.2 * fwd), 120.0, -80.0, -10.0),
            "fist": (unit(0.15 * lat - UP + 0.2 * fwd), 85.0, 0.0, 0.0),
            "thumbs-up": (unit(0.15 * lat - UP + 0.2 * fwd), 85.0, 0.0, 0.0),
            "ok": (unit(0.15 * lat - UP + 0.2 * fwd), 95.0, -30.0, 0.0),
        }[gesture]
        upper, elbow, pron, wflex = spec
        sk.arm_rotations(L, side, math.radians(elbow), math.radians(pron), (math.radians(wflex), 0.0))
        S, E = sk.head(f"upperarm01.{side}"), sk.head(f"lowerarm01.{side}")
        R = align(unit(E - S), upper)
        # roll about the new upper arm so that the elbow bends forward (the forearm towards +fwd)
        c = self._chain_with(L, side, R)
        f_dir = unit(c.wrist - c.elbow)
        perp = f_dir - (f_dir @ upper) * upper
        want = fwd + (UP if elbow > 60 else 0.0) * 0.3
        want = want - (want @ upper) * upper
        if np.linalg.norm(perp) > 1e-6 and np.linalg.norm(want) > 1e-6:
            ang = math.atan2(float(cross3(unit(perp), unit(want)) @ upper), float(unit(perp) @ unit(want)))
            R = rotation(upper, ang) @ R
        L[sk.idx[f"upperarm01.{side}"]] = R

    def _chain_with(self, L: np.ndarray, side: str, R: np.ndarray) -> _Chain:
        L2 = L.copy()
        L2[self.skeleton.idx[f"upperarm01.{side}"]] = R
        return self._chain(L2, side, np.zeros(3))

    # ----- the pose -----------------------------------------------------------------------------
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
        look_at: np.ndarray | None = None,
    ):
        """Place the person at (x, y) facing ``yaw`` and make ``gesture`` with the gesturing hand."""
        if gesture not in GESTURES:
            raise ValueError(f"unknown gesture {gesture!r}; expected one of {GESTURES}")
        pointing = gesture in POINTING_GESTURES
        if pointing and target is None:
            raise ValueError(f"gesture {gesture!r} needs a target point to aim at")
        sk, rig = self.skeleton, self.rig
        L = sk.identity()
        shift, A = self._legs(L)
        Wb = np.eye(4)
        Wb[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        Wb[:3, 3] = (x, y, 0.0)
        M = Wb @ A  # Anny frame -> world
        Minv = np.linalg.inv(M)
        to_anny = lambda p: Minv[:3, :3] @ np.asarray(p, float).reshape(3) + Minv[:3, 3]
        focus = target if target is not None else look_at
        if focus is not None:
            dv = to_anny(focus) - sk.head("head")
            yaw_h = float(np.clip(math.atan2(dv[0], -dv[1]), -1.1, 1.1))
            pitch = float(np.clip(math.atan2(-dv[2], math.hypot(dv[0], dv[1])), -0.4, 0.8))
            sk.head_rotations(L, yaw_h, pitch)
        side = self._side[self.params.hand]
        other = "L" if side == "R" else "R"
        shapes = {s: HAND_SHAPES[gesture if s == side else "relaxed"].jittered(rng) for s in (side, other)}
        for s in (side, other):
            sk.hand_rotations(L, s, shapes[s])
        self._arm_at_rest_like(L, other, "relaxed")
        if pointing:
            wrist = tuple(math.radians(v) for v in wrist_deviation_deg)
            L[sk.idx[f"upperarm01.{side}"]] = self._solve_point(L, side, to_anny(target), math.radians(elbow_flex_deg), wrist, shift)
        else:
            self._arm_at_rest_like(L, side, gesture)
        return self._result(*rig.bones(self._clothed, L, shift), M, side, other, pointing)

    def _result(
        self, G: np.ndarray, posed_heads: np.ndarray, T: np.ndarray, M: np.ndarray, side: str, other: str, pointing: bool
    ) -> HumanPose:
        """The pose from the posed bones (:meth:`BodyRig.bones`); the skinned vertices (hand points, meshes)
        are computed on first use, which the sampler's visibility tests never need."""
        sk = self.skeleton
        R, t = M[:3, :3], M[:3, 3]
        world = functools.cache(lambda: self.rig.skin(self._clothed.vertices, T) @ R.T + t)
        heads = posed_heads @ R.T + t
        i = sk.idx
        c = self._chain_of(G, posed_heads, side)
        S = heads[i[f"upperarm01.{side}"]]
        tip = R @ (c.tip + posed_heads[i[f"upperarm01.{side}"]]) + t
        direction = R @ c.direction
        eye = (heads[i["eye.R"]] + heads[i["eye.L"]]) / 2
        mcp = heads[i[f"finger2-1.{side}"]]
        palm = (heads[i[f"wrist.{side}"]] + heads[i[f"finger3-1.{side}"]] + mcp + heads[i[f"finger5-1.{side}"]]) / 4
        keypoints = {
            "head": heads[i["head"]] + R @ (G[i["head"]] @ _HEAD_CENTRE),
            "eye": eye,
            "neck": heads[i["neck01"]],
            "pelvis": heads[i["root"]],
            "shoulder": S,
            "elbow": heads[i[f"lowerarm01.{side}"]],
            "wrist": heads[i[f"wrist.{side}"]],
            "index_tip": tip,
            "index_base": mcp,
            "palm_center": palm,
            "other_wrist": heads[i[f"wrist.{other}"]],
        }
        ray = Ray(tip, direction) if pointing else None
        return HumanPose(
            {},
            keypoints,
            direction / np.linalg.norm(direction),
            ray,
            lambda: world()[self._hand_vertex_index(side)],
            lambda: self._meshes(world()),
        )

    def _hand_vertex_index(self, side: str) -> np.ndarray:
        """The vertices of one hand's faces (read-only)."""
        return self._topology.hand_vertices[side]

    def _meshes(self, world: np.ndarray) -> tuple[VisualPart, ...]:
        """The posed body split into the instance groups: gesturing hand, other hand, the rest."""
        rig = self.rig
        normals = vertex_normals(world, rig.faces)
        out = []
        for instance, used, faces in self._topology.groups[self._side[self.params.hand]]:
            mesh = trimesh.Trimesh(world[used], faces.copy(), vertex_normals=normals[used], process=False, validate=False)
            out.append(
                VisualPart(f"body/{instance}", mesh, (1.0, 1.0, 1.0), instance, roughness=0.75, vertex_colors=self.dressed.colors[used])
            )
        return tuple(out)

    def triangles(self) -> int:
        return int(len(self.rig.faces))
