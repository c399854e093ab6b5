"""Joint axes and rotations of the Anny skeleton: arms, hands, head and legs in anatomical terms.

Everything here works in Anny's frame (z up, the body faces -y, its left is +x)
on one rest body. Joint angles are absolute where the rest pose defines a
reference (elbow flexion from a straight arm, finger joints from a straight
chain), so a gesture means the same on every phenotype. Rotations are the
world-axis, about-the-head rotations that :meth:`sim.body.rig.BodyRig.pose`
takes; axes are taken in the rest frame and carried by the parent's rotation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.body.hand import _RELAX, _SPREAD, HandShape
from sim.body.rig import BodyRig, RestBody
from sim.transforms import align, rodrigues, unit

FINGER_NUMBERS = {"index": 2, "middle": 3, "ring": 4, "little": 5}
FORWARD = np.array([0.0, -1.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])
LEFT = np.array([1.0, 0.0, 0.0])


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` (radians) about the unit ``axis``."""
    return rodrigues(axis, np.array([angle]))[0]


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (a cached array handed to many callers)."""
    a.setflags(write=False)
    return a


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, in Python floats (the same IEEE products and differences, so the same
    bits, without np.cross's axis handling: 25x faster on one pair)."""
    a0, a1, a2 = np.asarray(a, dtype=np.float64).tolist()
    b0, b1, b2 = np.asarray(b, dtype=np.float64).tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def signed_angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """Angle from a to b about ``axis`` (radians, right-handed), after projecting both onto its plane."""
    a = a - (a @ axis) * axis
    b = b - (b @ axis) * axis
    return math.atan2(float(cross3(a, b) @ axis), float(a @ b))


# Hand shapes use sim.body.hand.HandShape's angles (fingers: MCP flexion, MCP spread, PIP, DIP; thumb: CMC
# abduction, CMC flexion, MCP, IP), here absolute for the fingers (0: a straight finger in the palm's
# plane) and relative to the rest thumb; the fist's curl is Anny's, the relaxed hand and spread the mannequin's.
_CURL = np.tile([80.0, 0.0, 95.0, 50.0], (4, 1))
_POINT = np.vstack([[0.0, 0, 0, 0], _CURL[1:]])
_OPEN = np.stack([np.zeros(4), _SPREAD * 1.6, np.zeros(4), np.zeros(4)], 1)
_OK = np.vstack([[40.0, 0, 55, 35], np.stack([np.zeros(3), _SPREAD[1:] * 1.5, np.zeros(3), np.zeros(3)], 1)])

#: The eight gestures on the Anny hand.
HAND_SHAPES: dict[str, HandShape] = {
    "point": HandShape(_POINT, [-10.0, 35, 30, 25]),
    "point-thumb-out": HandShape(_POINT, [25.0, -5, 0, 5]),
    "open-palm": HandShape(_OPEN, [20.0, -5, 5, 5]),
    "wave": HandShape(_OPEN, [20.0, -5, 5, 5]),
    "fist": HandShape(_CURL, [-10.0, 45, 35, 30]),
    "thumbs-up": HandShape(_CURL, [30.0, -10, 0, 0]),
    "ok": HandShape(_OK, [-5.0, 40, 25, 30]),
    "relaxed": HandShape(_RELAX, [5.0, 10, 10, 12]),
}


def palm_normal_at(heads: np.ndarray, idx: dict[str, int], side: str) -> np.ndarray:
    """Out of the palm of bone heads ``heads`` (``idx``: bone name -> row): -s (middle MCP - wrist) x
    (index MCP - little MCP), s = +1 right, -1 left; unit length."""
    s = 1.0 if side == "R" else -1.0
    W, M = heads[idx[f"wrist.{side}"]], heads[idx[f"finger3-1.{side}"]]
    radial = heads[idx[f"finger2-1.{side}"]] - heads[idx[f"finger5-1.{side}"]]
    return unit(-s * cross3(M - W, radial))


class Skeleton:
    """Named joints of one rest body and the rotations that pose them."""

    def __init__(self, rig: BodyRig, rest: RestBody) -> None:
        self.rig, self.rest = rig, rest
        self.idx = rig.bone_index
        self.heads = rest.heads
        self.tip_vertex = {side: self._tip_vertex(side) for side in ("R", "L")}
        # Rest-geometry constants and joint rotations, worked out once per body: the sampler poses a
        # person several times a scene with the same hand shapes and the same few pronation angles.
        self._normal = {side: _frozen(self._palm_normal(side)) for side in ("R", "L")}
        self._radial = {side: _frozen(self._radial_of(side)) for side in ("R", "L")}
        self._arm_axes = {side: self._arm_axes_of(side) for side in ("R", "L")}
        self._hands: dict[tuple[str, bytes, bytes], tuple[tuple[int, np.ndarray], ...]] = {}
        self._turns: dict[tuple[str, str, float], np.ndarray] = {}

    def head(self, name: str) -> np.ndarray:
        return self.heads[self.idx[name]]

    def identity(self) -> np.ndarray:
        return np.broadcast_to(np.eye(3), (len(self.rig.bone_labels), 3, 3)).copy()

    # ----- hand geometry at rest ------------------------------------------------------------------
    def palm_normal(self, side: str) -> np.ndarray:
        """Out of the palm (rest): -s (middle - wrist) x (index MCP - little MCP), s = +1 right, -1 left (read-only)."""
        return self._normal[side]

    def radial(self, side: str) -> np.ndarray:
        """Across the palm towards the thumb (rest), orthogonal to the palm normal (read-only)."""
        return self._radial[side]

    def _palm_normal(self, side: str) -> np.ndarray:
        return palm_normal_at(self.heads, self.idx, side)

    def _radial_of(self, side: str) -> np.ndarray:
        n = self._palm_normal(side)
        r = self.head(f"finger2-1.{side}") - self.head(f"finger5-1.{side}")
        return unit(r - (r @ n) * n)

    def _arm_axes_of(self, side: str) -> dict[str, Any]:
        """The rest arm's joint axes (:meth:`arm_rotations`): forearm, elbow axis and angle, the wrist's two axes."""
        S, E, Wr = (self.head(f"{b}.{side}") for b in ("upperarm01", "lowerarm01", "wrist"))
        u, f = unit(E - S), unit(Wr - E)
        n, r = self.palm_normal(side), self.radial(side)
        d = unit(self.head(f"finger3-1.{side}") - Wr)
        return {
            "forearm": _frozen(f),
            "elbow": _frozen(unit(cross3(u, f))),
            "straight": math.acos(float(np.clip(u @ f, -1, 1))),
            "deviation": _frozen(unit(cross3(d, r))),
            "flexion": _frozen(unit(cross3(d, n))),
        }

    def _turn(self, side: str, axis: str, angle: float) -> np.ndarray:
        """``rotation`` about one of the arm's rest axes (:meth:`_arm_axes_of`), kept per (axis, angle) (read-only)."""
        key = (side, axis, angle)
        R = self._turns.get(key)
        if R is None:
            R = self._turns[key] = _frozen(rotation(self._arm_axes[side][axis], angle))
        return R

    def _tip_vertex(self, side: str) -> int:
        """The index fingertip: the vertex of the distal phalanx that reaches furthest along it."""
        b = self.idx[f"finger2-3.{side}"]
        cand = np.flatnonzero(self.rig.dominant_bone == b)
        axis = unit(self.head(f"finger2-3.{side}") - self.head(f"finger2-2.{side}"))
        return int(cand[np.argmax((self.rest.vertices[cand] - self.head(f"finger2-3.{side}")) @ axis)])

    def distal_axis(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """(origin, unit direction) of the index's distal axis at rest: from the DIP joint through the tip's extent."""
        d = self.head(f"finger2-3.{side}")
        axis = unit(self.rest.vertices[self.tip_vertex[side]] - d)
        return d, axis

    # ----- joint rotations (axes from the rest geometry; a parent's rotation carries them) ------
    def hand_rotations(self, L: np.ndarray, side: str, shape: HandShape) -> None:
        """Set the finger and thumb joints of one hand for ``shape`` (absolute finger angles)."""
        key = (side, shape.fingers.tobytes(), shape.thumb.tobytes())
        rows = self._hands.get(key)
        if rows is None:
            out = np.zeros_like(L)
            bones = self._hand_rotations(out, side, shape)
            rows = self._hands[key] = tuple((b, _frozen(out[b].copy())) for b in bones)
        for b, R in rows:
            L[b] = R

    def _hand_rotations(self, L: np.ndarray, side: str, shape: HandShape) -> list[int]:
        """:meth:`hand_rotations` worked out: sets the joints in L, returns their bone indices."""
        n = self.palm_normal(side)
        s = 1.0 if side == "R" else -1.0
        set_bones: list[int] = []
        for k, num in enumerate(FINGER_NUMBERS.values()):
            names = [f"metacarpal{num - 1}.{side}"] + [f"finger{num}-{j}.{side}" for j in (1, 2, 3)]
            pts = [self.head(b) for b in names]
            tip = pts[3] + (pts[3] - pts[2]) * 0.8
            segs = [unit(b - a) for a, b in zip(pts, pts[1:] + [tip])]  # metacarpal, proximal, middle, distal
            mcp_flex, spread, pip, dip = np.radians(shape.fingers[k])
            for j, (bone, target) in enumerate(zip(names[1:], (mcp_flex, pip, dip))):
                axis = unit(cross3(segs[j + 1], n))  # across the finger: flexion turns it towards the palm
                R = rotation(axis, target - signed_angle(segs[j], segs[j + 1], axis))
                if j == 0:  # MCP spread about the palm normal, + towards the thumb
                    R = rotation(n, -s * spread) @ R
                L[self.idx[bone]] = R
                set_bones.append(self.idx[bone])
        t_abd, t_flex, t_mcp, t_ip = np.radians(shape.thumb)
        names = [f"finger1-{j}.{side}" for j in (1, 2, 3)]
        along = unit(self.head(f"finger3-1.{side}") - self.head(f"wrist.{side}"))
        L[self.idx[names[0]]] = rotation(n, -s * t_abd) @ rotation(along, -s * t_flex)
        set_bones.append(self.idx[names[0]])
        for bone, nxt, angle in ((names[1], names[2], t_mcp), (names[2], None, t_ip)):
            a = self.head(bone)
            b = self.head(nxt) if nxt else a + (a - self.head(names[1]))
            L[self.idx[bone]] = rotation(unit(cross3(unit(b - a), n)), angle)
            set_bones.append(self.idx[bone])
        return set_bones

    def arm_rotations(self, L: np.ndarray, side: str, elbow: float, pron: float, wrist: tuple[float, float]) -> None:
        """Elbow flexion (radians from a straight arm), forearm pronation (split over the two forearm
        bones) and wrist flexion (+ towards the palm) and deviation (+ towards the thumb)."""
        turn = self._turn
        twist = turn(side, "forearm", pron / 2.0)
        L[self.idx[f"lowerarm01.{side}"]] = turn(side, "elbow", elbow - self._arm_axes[side]["straight"]) @ twist
        L[self.idx[f"lowerarm02.{side}"]] = twist
        L[self.idx[f"wrist.{side}"]] = turn(side, "deviation", wrist[1]) @ turn(side, "flexion", wrist[0])

    def head_rotations(self, L: np.ndarray, yaw: float, pitch: float) -> None:
        """Turn the head (yaw about up, then pitch down about the left axis), spread over the neck and head."""
        bones = ("neck01", "neck02", "neck03", "head")
        R_total = rotation(UP, yaw) @ rotation(LEFT, pitch)
        # equal shares: the fourth root of the rotation, by axis-angle
        angle = math.acos(float(np.clip((np.trace(R_total) - 1) / 2, -1, 1)))
        if angle < 1e-12:
            return
        w = np.array([R_total[2, 1] - R_total[1, 2], R_total[0, 2] - R_total[2, 0], R_total[1, 0] - R_total[0, 1]])
        share = rotation(unit(w), angle / len(bones))
        for b in bones:
            L[self.idx[b]] = share

    def leg_rotations(self, L: np.ndarray, side: str, ankle_target: np.ndarray, hip_shift: np.ndarray) -> None:
        """Aim a straight-ish leg from its (shifted) hip at an ankle position, the foot kept level."""
        hip, ankle = self.head(f"upperleg01.{side}"), self.head(f"foot.{side}")
        R = align(unit(ankle - hip), unit(ankle_target - (hip + hip_shift)))
        L[self.idx[f"upperleg01.{side}"]] = R
        L[self.idx[f"foot.{side}"]] = R.T
