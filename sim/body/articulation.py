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

import numpy as np

from sim.body.rig import BodyRig, RestBody
from sim.hand import _RELAX, _SPREAD, HandShape
from sim.transforms import align, rodrigues, unit

FINGER_NUMBERS = {"index": 2, "middle": 3, "ring": 4, "little": 5}
FORWARD = np.array([0.0, -1.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])
LEFT = np.array([1.0, 0.0, 0.0])


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` (radians) about the unit ``axis``."""
    return rodrigues(axis, np.array([angle]))[0]


def signed_angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """Angle from a to b about ``axis`` (radians, right-handed), after projecting both onto its plane."""
    a = a - (a @ axis) * axis
    b = b - (b @ axis) * axis
    return math.atan2(float(np.cross(a, b) @ axis), float(a @ b))


# Hand shapes use sim.hand.HandShape's angles (fingers: MCP flexion, MCP spread, PIP, DIP; thumb: CMC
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


class Skeleton:
    """Named joints of one rest body and the rotations that pose them."""

    def __init__(self, rig: BodyRig, rest: RestBody) -> None:
        self.rig, self.rest = rig, rest
        self.idx = rig.bone_index
        self.heads = rest.heads
        self.tip_vertex = {side: self._tip_vertex(side) for side in ("R", "L")}

    def head(self, name: str) -> np.ndarray:
        return self.heads[self.idx[name]]

    def identity(self) -> np.ndarray:
        return np.broadcast_to(np.eye(3), (len(self.rig.bone_labels), 3, 3)).copy()

    # ----- hand geometry at rest ------------------------------------------------------------------
    def palm_normal(self, side: str) -> np.ndarray:
        """Out of the palm (rest): -s (middle - wrist) x (index MCP - little MCP), s = +1 right, -1 left."""
        s = 1.0 if side == "R" else -1.0
        W, M = self.head(f"wrist.{side}"), self.head(f"finger3-1.{side}")
        radial = self.head(f"finger2-1.{side}") - self.head(f"finger5-1.{side}")
        return unit(-s * np.cross(M - W, radial))

    def radial(self, side: str) -> np.ndarray:
        """Across the palm towards the thumb (rest), orthogonal to the palm normal."""
        n = self.palm_normal(side)
        r = self.head(f"finger2-1.{side}") - self.head(f"finger5-1.{side}")
        return unit(r - (r @ n) * n)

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
        n = self.palm_normal(side)
        s = 1.0 if side == "R" else -1.0
        for k, num in enumerate(FINGER_NUMBERS.values()):
            names = [f"metacarpal{num - 1}.{side}"] + [f"finger{num}-{j}.{side}" for j in (1, 2, 3)]
            pts = [self.head(b) for b in names]
            tip = pts[3] + (pts[3] - pts[2]) * 0.8
            segs = [unit(b - a) for a, b in zip(pts, pts[1:] + [tip])]  # metacarpal, proximal, middle, distal
            mcp_flex, spread, pip, dip = np.radians(shape.fingers[k])
            for j, (bone, target) in enumerate(zip(names[1:], (mcp_flex, pip, dip))):
                axis = unit(np.cross(segs[j + 1], n))  # across the finger: flexion turns it towards the palm
                R = rotation(axis, target - signed_angle(segs[j], segs[j + 1], axis))
                if j == 0:  # MCP spread about the palm normal, + towards the thumb
                    R = rotation(n, -s * spread) @ R
                L[self.idx[bone]] = R
        t_abd, t_flex, t_mcp, t_ip = np.radians(shape.thumb)
        names = [f"finger1-{j}.{side}" for j in (1, 2, 3)]
        along = unit(self.head(f"finger3-1.{side}") - self.head(f"wrist.{side}"))
        L[self.idx[names[0]]] = rotation(n, -s * t_abd) @ rotation(along, -s * t_flex)
        for bone, nxt, angle in ((names[1], names[2], t_mcp), (names[2], None, t_ip)):
            a = self.head(bone)
            b = self.head(nxt) if nxt else a + (a - self.head(names[1]))
            L[self.idx[bone]] = rotation(unit(np.cross(unit(b - a), n)), angle)

    def arm_rotations(self, L: np.ndarray, side: str, elbow: float, pron: float, wrist: tuple[float, float]) -> None:
        """Elbow flexion (radians from a straight arm), forearm pronation (split over the two forearm
        bones) and wrist flexion (+ towards the palm) and deviation (+ towards the thumb)."""
        S, E, Wr = (self.head(f"{b}.{side}") for b in ("upperarm01", "lowerarm01", "wrist"))
        u, f = unit(E - S), unit(Wr - E)
        axis = unit(np.cross(u, f))
        current = math.acos(float(np.clip(u @ f, -1, 1)))
        L[self.idx[f"lowerarm01.{side}"]] = rotation(axis, elbow - current) @ rotation(f, pron / 2.0)
        L[self.idx[f"lowerarm02.{side}"]] = rotation(f, pron / 2.0)
        n, r = self.palm_normal(side), self.radial(side)
        d = unit(self.head(f"finger3-1.{side}") - Wr)
        L[self.idx[f"wrist.{side}"]] = rotation(unit(np.cross(d, r)), wrist[1]) @ rotation(unit(np.cross(d, n)), wrist[0])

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

