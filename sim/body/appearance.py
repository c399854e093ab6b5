"""What the person looks like: skin, face details, hair and clothes on the Anny mesh, from the seed.

Everything is per vertex of the rest mesh: a region label per vertex (face,
scalp, eyes, lips, brows, nails, shirt, sleeves, trousers, shoes...), colours
with smooth variation, and outward offsets where a garment or hair stands off
the body (applied before skinning, so they move with it). Hands get what makes
real ones look like hands (:func:`hand_map`): palms and finger pads lighter and
pinker than the backs (they hold far less melanin), lighter fingernails on the
backs of the finger tips, and darker creases across the finger joints.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from sim.body.articulation import palm_normal_at
from sim.body.rig import BodyRig, Phenotype, RestBody
from sim.world.parts import hsv_to_rgb

Color = tuple[float, float, float]

#: Skin tones across the Fitzpatrick range, I to VI (sRGB); samples interpolate between neighbours.
FITZPATRICK = np.array(
    [[0.96, 0.83, 0.74], [0.90, 0.72, 0.60], [0.80, 0.60, 0.46], [0.66, 0.46, 0.32], [0.47, 0.31, 0.21], [0.29, 0.18, 0.12]]
)
HAIR_COLORS = np.array(
    [
        [0.04, 0.03, 0.03],
        [0.16, 0.10, 0.06],
        [0.34, 0.22, 0.12],
        [0.62, 0.48, 0.30],
        [0.80, 0.68, 0.45],
        [0.50, 0.22, 0.10],
        [0.60, 0.60, 0.58],
    ]
)
EYE_COLORS = np.array([[0.25, 0.14, 0.07], [0.38, 0.25, 0.12], [0.30, 0.40, 0.22], [0.30, 0.42, 0.55]])
HAIR_STYLES = ("bald", "buzz", "short", "medium", "long")
TOPS = ("shirt", "jacket")
BOTTOMS = ("trousers", "shorts", "skirt")
PATTERNS = ("plain", "stripes", "checks", "melange")
_HAIR_THICKNESS = {"bald": 0.0, "buzz": 0.002, "short": 0.008, "medium": 0.014, "long": 0.018}


def fitzpatrick_color(tones: np.ndarray) -> np.ndarray:
    """(N,3) sRGB skin colours of tones on the scale (0 = type I ... 5 = type VI), between the anchors linearly."""
    t = np.asarray(tones, dtype=np.float64)
    i = np.minimum(t.astype(int), len(FITZPATRICK) - 2)
    return FITZPATRICK[i] + (t - i)[:, None] * (FITZPATRICK[i + 1] - FITZPATRICK[i])


def nearest_skin_tone(color) -> float:
    """The tone (to 0.05 of a type) whose colour is nearest to an sRGB ``color``."""
    t = np.linspace(0, len(FITZPATRICK) - 1, 101)
    return float(t[np.argmin(np.linalg.norm(fitzpatrick_color(t) - np.asarray(color, dtype=np.float64), axis=1))])


@dataclass(frozen=True)
class Garment:
    color: Color
    pattern: str = "plain"
    pattern_color: Color = (1.0, 1.0, 1.0)
    pattern_scale: float = 0.04  # metres per stripe or check

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ValueError(f"Garment.pattern must be one of {PATTERNS}, got {self.pattern!r}")
        if not 0.01 <= self.pattern_scale <= 0.2:
            raise ValueError(f"Garment.pattern_scale must be in [0.01, 0.2] m, got {self.pattern_scale}")


@dataclass(frozen=True)
class Appearance:
    skin_tone: float = 2.0  # Fitzpatrick type - 1, 0 (I) to 5 (VI)
    hair_style: str = "short"
    hair_color: Color = (0.16, 0.10, 0.06)
    eye_color: Color = (0.25, 0.14, 0.07)
    top: str = "shirt"
    long_sleeves: bool = False
    top_garment: Garment = Garment((0.20, 0.35, 0.60))
    bottom: str = "trousers"
    bottom_garment: Garment = Garment((0.16, 0.22, 0.36))
    shoe_color: Color = (0.06, 0.06, 0.06)
    variation_seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.skin_tone <= len(FITZPATRICK) - 1:
            raise ValueError(f"Appearance.skin_tone must be in [0, {len(FITZPATRICK) - 1}] (Fitzpatrick I-VI), got {self.skin_tone}")
        for name, options in (("hair_style", HAIR_STYLES), ("top", TOPS), ("bottom", BOTTOMS)):
            if getattr(self, name) not in options:
                raise ValueError(f"Appearance.{name} must be one of {options}, got {getattr(self, name)!r}")

    @property
    def skin_color(self) -> Color:
        return tuple(float(v) for v in fitzpatrick_color(np.array([self.skin_tone]))[0])  # type: ignore[return-value]

    @classmethod
    def sample(cls, rng: np.random.Generator, **overrides) -> Appearance:
        """Every field drawn in a fixed order before ``overrides`` replace some."""
        skin = float(rng.uniform(0.0, len(FITZPATRICK) - 1))
        style = HAIR_STYLES[int(rng.choice(len(HAIR_STYLES), p=[0.12, 0.13, 0.35, 0.22, 0.18]))]
        hair = tuple(np.clip(HAIR_COLORS[rng.integers(len(HAIR_COLORS))] * rng.uniform(0.85, 1.15), 0, 1).tolist())
        eye = tuple(EYE_COLORS[rng.integers(len(EYE_COLORS))].tolist())
        top = TOPS[int(rng.uniform() < 0.3)]
        long_sleeves = bool(rng.uniform() < (0.9 if top == "jacket" else 0.4))
        top_g = _garment(rng)
        bottom = BOTTOMS[int(rng.choice(3, p=[0.65, 0.17, 0.18]))]
        bottom_g = _garment(rng, dark=True)
        shoes = tuple(
            (np.array([[0.06, 0.06, 0.06], [0.85, 0.85, 0.83], [0.35, 0.22, 0.12], [0.20, 0.20, 0.25]])[rng.integers(4)]).tolist()
        )
        seed = int(rng.integers(2**31))
        a = cls(skin, style, hair, eye, top, long_sleeves, top_g, bottom, bottom_g, shoes, seed)
        return replace(a, **overrides) if overrides else a


def _garment(rng: np.random.Generator, dark: bool = False) -> Garment:
    h, s, v = rng.uniform(0, 1), rng.uniform(0.05, 0.75), rng.uniform(0.12, 0.55) if dark else rng.uniform(0.2, 0.95)
    pattern = PATTERNS[int(rng.choice(4, p=[0.55, 0.18, 0.12, 0.15] if not dark else [0.8, 0.05, 0.05, 0.1]))]
    other = hsv_to_rgb((h + rng.uniform(0.3, 0.7)) % 1.0, rng.uniform(0.0, 0.6), rng.uniform(0.2, 1.0))
    return Garment(hsv_to_rgb(h, s, v), pattern, other, float(rng.uniform(0.02, 0.07)))


# ----- regions ------------------------------------------------------------------------------------
REGIONS = ("skin", "scalp", "brow", "lips", "sclera", "iris", "pupil", "inner", "top", "sleeve", "bottom", "shoe", "nail")


@dataclass(frozen=True)
class Dressed:
    """Per-vertex colours (V,3 sRGB), outward offsets (V,) and region ids (V,) of one person."""

    colors: np.ndarray
    offsets: np.ndarray
    regions: np.ndarray


@dataclass(frozen=True)
class _Labels:
    """A rig's per-vertex segmentation masks (by Anny's region name), the arms' vertices per side and the
    hands' map (from Anny's default body: it follows the mesh, not the shape): the topology's part of
    :func:`dress`, the same for every person."""

    is_label: dict[str, np.ndarray]
    body: np.ndarray  # not head, hands, feet, eyes or mouth/eye cavities
    on_arm: dict[str, np.ndarray]  # body vertices whose dominant bone is an upper or lower arm bone or the wrist
    hands: HandMap


@functools.lru_cache(maxsize=4)
def _labels(rig: BodyRig) -> _Labels:
    label = _vertex_region_labels(rig)
    names, idx = rig.region_names, rig.bone_index
    is_label = {n: _frozen(label == names.index(n)) for n in names}
    hands = is_label["hand.L"] | is_label["hand.R"]
    feet = is_label["foot.L"] | is_label["foot.R"]
    eyes = is_label["eye_front.L"] | is_label["eye_front.R"] | is_label["eye_back.L"] | is_label["eye_back.R"]
    inner = is_label["mouth_cavity"] | is_label["tongue"] | is_label["eye_cavity.L"] | is_label["eye_cavity.R"]
    body = _frozen(~(is_label["head"] | hands | feet | eyes | inner))
    # the wrist bone too: a few body vertices at the wrist weigh most on it (left out, they took the shirt's colour)
    arm_bones = {s: {idx[f"{b}.{s}"] for b in ("upperarm01", "upperarm02", "lowerarm01", "lowerarm02", "wrist")} for s in ("L", "R")}
    on_arm = {s: _frozen(body & np.isin(rig.dominant_bone, list(arm_bones[s]))) for s in ("L", "R")}
    return _Labels(is_label, body, on_arm, hand_map(rig, rig.rest(Phenotype()), hands))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# ----- hands --------------------------------------------------------------------------------------
#: The finger joints whose creases show (bone whose head is the joint): MCP, PIP and DIP of each finger and the
#: thumb's MCP and IP.
_CREASE_JOINTS = tuple(f"finger{k}-{j}" for k in (2, 3, 4, 5) for j in (1, 2, 3)) + ("finger1-2", "finger1-3")
_DISTAL = tuple(f"finger{k}-3" for k in (1, 2, 3, 4, 5))


@dataclass(frozen=True)
class HandMap:
    """Where each vertex lies on its hand (zeros off the hands), from the rest mesh: ``palmar`` +1 on the palm
    and the finger pads, -1 on the back of the hand and fingers (the cosine of the vertex's direction from its
    bone's axis with the palm normal, taken square to that axis); ``crease`` 1 on the finger joints' lines,
    falling to 0 within :data:`CREASE_HALF_WIDTH`; ``nail`` the fingernail weight (1 on the nail plate, 0
    off it, soft at its edges); ``tip`` how far along a finger tip's distal phalanx (0 at the last joint, 1 at
    the tip); ``blend`` how much of the hands' look a vertex takes: 1 on the hand, falling to 0 over
    :data:`WRIST_BLEND` of the forearm (no seam at the wrist; ``palmar`` is set there too)."""

    hand: np.ndarray  # (V,) bool
    blend: np.ndarray
    palmar: np.ndarray
    crease: np.ndarray
    nail: np.ndarray
    tip: np.ndarray


WRIST_BLEND = (-0.05, 0.0)  # m along the wrist-to-middle-MCP axis from the wrist: the hands' look fades in
CREASE_HALF_WIDTH = 0.003  # m, half the width of a crease's dark band
NAIL_PALMAR = -0.45  # palmar below this (the back of the tip) is nail, from NAIL_TIP along the distal phalanx
NAIL_TIP = 0.35


def _smoothstep(x: np.ndarray, a: float, b: float) -> np.ndarray:
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _bone_axis(rig: BodyRig, heads: np.ndarray, b: int, side: str) -> np.ndarray:
    """Unit axis of bone ``b`` of a hand: to its child's head; a finger tip along its parent's direction; the
    wrist (and forearm end) towards the middle finger's MCP."""
    name = rig.bone_labels[b].split(".")[0]
    idx = rig.bone_index
    if name in ("wrist", "lowerarm02"):
        d = heads[idx[f"finger3-1.{side}"]] - heads[idx[f"wrist.{side}"]]
    elif name in _DISTAL:
        d = heads[b] - heads[rig.bone_parents[b]]
    else:
        d = heads[np.flatnonzero(rig.bone_parents == b)].mean(axis=0) - heads[b]
    return d / np.linalg.norm(d)


def hand_map(rig: BodyRig, rest: RestBody, hands: np.ndarray) -> HandMap:
    """The :class:`HandMap` of the vertices in the mask ``hands`` (both hands), from ``rest``'s geometry."""
    V = rig.n_vertices
    palmar, crease, nail, tip, blend = (np.zeros(V) for _ in range(5))
    P, H, idx = rest.vertices, rest.heads, rig.bone_index
    for side in ("R", "L"):
        n = palm_normal_at(H, idx, side)
        on_side = hands & np.isin(rig.dominant_bone, [i for name, i in idx.items() if name.endswith(f".{side}")])
        wrist = H[idx[f"wrist.{side}"]]
        along = (P - wrist) @ _bone_axis(rig, H, idx[f"wrist.{side}"], side)
        near = on_side | (np.isin(rig.dominant_bone, [idx[f"lowerarm02.{side}"], idx[f"wrist.{side}"]]) & (along > WRIST_BLEND[0]))
        blend[near] = _smoothstep(along[near], *WRIST_BLEND)
        for b in np.unique(rig.dominant_bone[near]):
            m = np.flatnonzero(near & (rig.dominant_bone == b))
            axis = _bone_axis(rig, H, int(b), side)
            pad = n - (n @ axis) * axis
            o = P[m] - H[b]
            t = o @ axis
            across = o - t[:, None] * axis
            palmar[m] = across @ (pad / np.linalg.norm(pad)) / np.maximum(np.linalg.norm(across, axis=1), 1e-9)
            name = rig.bone_labels[b].split(".")[0]
            if name in _DISTAL and on_side[m].all():
                tip[m] = np.clip(t / max(float(t.max()), 1e-9), 0.0, 1.0)
                nail[m] = (
                    _smoothstep(-palmar[m], -NAIL_PALMAR - 0.15, -NAIL_PALMAR + 0.1)
                    * _smoothstep(tip[m], NAIL_TIP - 0.1, NAIL_TIP + 0.05)
                    * (1.0 - _smoothstep(tip[m], 0.93, 1.0))
                )
        for joint in _CREASE_JOINTS:
            j = idx[f"{joint}.{side}"]
            axis = _bone_axis(rig, H, j, side)
            near = on_side & np.isin(rig.dominant_bone, [j, rig.bone_parents[j]])
            d = np.abs((P[near] - H[j]) @ axis)
            crease[near] = np.maximum(crease[near], 1.0 - _smoothstep(d, 0.0, CREASE_HALF_WIDTH))
    out = HandMap(hands, blend, palmar, crease, nail, tip)
    for a in (out.hand, out.blend, out.palmar, out.crease, out.nail, out.tip):
        _frozen(a)
    return out


def palm_colour(look: Appearance) -> np.ndarray:
    """The palm's sRGB colour (before the skin's own variation): the skin of a much lighter tone (palms hold far
    less melanin), pinker, with the hands' tint."""
    light = fitzpatrick_color(np.array([PALM_TONE_SHARE * look.skin_tone]))[0]
    return light * PALM_PINK * HAND_TINT


PALM_TONE_SHARE = 0.5  # the palm's tone as a share of the back's
PALM_PINK = np.array([1.03, 0.90, 0.88])
HAND_TINT = np.array([1.0, 0.89, 0.85])  # hands are redder than the face and the body (blood, sun)
PAD_TINT = np.array([1.0, 0.93, 0.92])  # the finger pads redder still
NAIL_COLOUR = np.array([0.93, 0.83, 0.80])  # a nail's plate over its bed, mixed into the palm colour
NAIL_EDGE = np.array([0.95, 0.92, 0.87])  # the free edge, lighter


def _hand_colours(look: Appearance, hm: HandMap, colors: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``colors`` with the hands' palms, pads, creases and nails (the hand vertices' skin colour replaced)."""
    h = hm.blend > 0
    out = colors.copy()
    skin = colors[h]
    palm = palm_colour(look)
    b = hm.blend[h][:, None]
    mottle = 1.0 + 0.03 * b[:, 0] * _smooth_noise(P[h], look.variation_seed + 5, 0.01, 8)
    w = b * _smoothstep(hm.palmar[h], -0.15, 0.45)[:, None]
    tinted = skin * (1.0 - b + b * HAND_TINT)
    c = (1.0 - w) * tinted + w * (palm * skin / np.asarray(look.skin_color))  # the skin's own variation kept
    c *= 1.0 - (1.0 - PAD_TINT) * (w * _smoothstep(hm.tip[h], 0.3, 0.8)[:, None])
    c *= mottle[:, None]
    dark = 1.0 - hm.crease[h] * np.where(hm.palmar[h] > 0, 0.28, 0.16)  # flexion creases deeper than knuckle lines
    c *= dark[:, None]
    nw = hm.nail[h][:, None]
    nail = 0.55 * palm + 0.45 * NAIL_COLOUR
    edge = _smoothstep(hm.tip[h], 0.78, 0.92)[:, None]
    nail = (1.0 - edge) * nail + edge * NAIL_EDGE
    c = (1.0 - nw) * c + nw * nail
    out[h] = c
    return out


def _vertex_region_labels(rig: BodyRig) -> np.ndarray:
    """Anny's segmentation label of each vertex (a face's label spread to its corners; the last face wins,
    which only matters on boundaries)."""
    assert rig.face_region is not None, "the rig asset has no face regions: rebuild it with pointcog export-body"
    out = np.zeros(rig.n_vertices, dtype=np.int64)
    out[rig.faces.ravel()] = np.repeat(rig.face_region.astype(np.int64), 3)
    return out


def _along(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Position of points along the segment a -> b (0 at a, 1 at b)."""
    d = b - a
    return (points - a) @ d / float(d @ d)


def _smooth_noise(points: np.ndarray, seed: int, scale: float, n: int = 6) -> np.ndarray:
    """Smooth 3D noise in about [-1, 1]: a sum of random plane waves of wavelength ~scale."""
    rng = np.random.default_rng(seed)
    k = rng.normal(size=(n, 3))
    k *= (2 * math.pi / scale) / np.linalg.norm(k, axis=1, keepdims=True) * rng.uniform(0.6, 1.4, (n, 1))
    phase = rng.uniform(0, 2 * math.pi, n)
    return np.sin(points @ k.T + phase).sum(axis=1) / math.sqrt(n / 2)


def _noise_at(points: np.ndarray, where: np.ndarray, seed: int, scale: float, n: int = 6) -> np.ndarray:
    """(V,) :func:`_smooth_noise` of ``points`` at the vertices in the mask ``where``, zero elsewhere."""
    out = np.zeros(len(points))
    out[where] = _smooth_noise(points[where], seed, scale, n)
    return out


def _pattern(g: Garment, points: np.ndarray, seed: int) -> np.ndarray:
    """(V,3) garment colour with its pattern, from rest positions (stripes run round the body)."""
    base = np.tile(np.asarray(g.color), (len(points), 1))
    other = np.asarray(g.pattern_color)

    def band(u: np.ndarray) -> np.ndarray:  # a square wave with soft edges: per-vertex colour cannot hold a hard one
        return np.clip(2.5 * np.sin(np.pi * u / g.pattern_scale), -1.0, 1.0) * 0.5 + 0.5

    if g.pattern == "stripes":
        w = band(points[:, 2])[:, None]
        base = (1 - w) * base + w * other
    elif g.pattern == "checks":
        w = (band(points[:, 2]) * 0.5 + band(points[:, 0] + 0.5 * points[:, 1]) * 0.5)[:, None]
        base = (1 - w) * base + w * (0.5 * base + 0.5 * other)
    elif g.pattern == "melange":
        base *= (1.0 + 0.12 * _smooth_noise(points, seed, 0.012, 10))[:, None]
    return base


def dress(rig: BodyRig, rest: RestBody, look: Appearance) -> Dressed:
    """Colours, offsets and regions of every vertex of ``rest`` for ``look``."""
    V = rig.n_vertices
    labels = _labels(rig)
    idx = rig.bone_index
    P = rest.vertices
    H = rest.heads
    region = np.full(V, REGIONS.index("skin"))
    is_label = labels.is_label
    head = is_label["head"]
    eye_r, eye_l = H[idx["eye.R"]], H[idx["eye.L"]]
    eye_z, eye_y = float((eye_r[2] + eye_l[2]) / 2), float((eye_r[1] + eye_l[1]) / 2)
    head_c = H[idx["head"]]
    # Scalp: the head above the brow and behind the face, down to the nape.
    forehead = P[:, 2] > eye_z + 0.035
    back = (P[:, 1] > head_c[1] - 0.01) & (P[:, 2] > eye_z - (0.05 if look.hair_style in ("medium", "long") else 0.02))
    ears = np.abs(P[:, 0]) > abs(eye_r[0]) + 0.035
    scalp = head & (forehead | back) & ~(ears & (P[:, 2] < eye_z + 0.02))
    region[scalp] = REGIONS.index("scalp")
    brow = (
        head
        & ~scalp
        & (P[:, 2] > eye_z + 0.012)
        & (P[:, 2] < eye_z + 0.028)
        & (P[:, 1] < eye_y + 0.02)
        & (np.abs(np.abs(P[:, 0]) - abs(eye_r[0])) < 0.022)
    )
    region[brow] = REGIONS.index("brow")
    mouth = P[is_label["mouth_cavity"]].mean(axis=0) if is_label["mouth_cavity"].any() else head_c
    front = P[head][:, 1].min()
    lips = head & (np.abs(P[:, 0]) < 0.026) & (np.abs(P[:, 2] - mouth[2]) < 0.011) & (P[:, 1] < front + 0.03)
    region[lips] = REGIONS.index("lips")
    eyes = is_label["eye_front.L"] | is_label["eye_front.R"] | is_label["eye_back.L"] | is_label["eye_back.R"]
    region[eyes] = REGIONS.index("sclera")
    for _eye, lab in ((eye_r, "R"), (eye_l, "L")):
        m = is_label[f"eye_front.{lab}"] | is_label[f"eye_back.{lab}"]
        if not m.any():
            continue
        on_eye = np.flatnonzero(m)
        apex = P[on_eye][np.argmin(P[on_eye][:, 1])]
        dist = np.linalg.norm(P[on_eye] - apex, axis=1)  # the eye's vertices only: the others are not relabelled
        region[on_eye[dist < 0.0058]] = REGIONS.index("iris")
        region[on_eye[dist < 0.0022]] = REGIONS.index("pupil")
    inner = is_label["mouth_cavity"] | is_label["tongue"] | is_label["eye_cavity.L"] | is_label["eye_cavity.R"]
    region[inner] = REGIONS.index("inner")
    feet = is_label["foot.L"] | is_label["foot.R"]
    region[feet] = REGIONS.index("shoe")
    region[labels.hands.nail > 0.5] = REGIONS.index("nail")
    # Clothes, from where a vertex lies along its limb.
    body = labels.body
    waist = float(H[idx["spine04"]][2] * 0.6 + H[idx["spine05"]][2] * 0.4)
    neck_z = float(H[idx["neck01"]][2]) - 0.01
    arm = np.zeros(V, bool)
    sleeve = np.zeros(V, bool)
    for s in ("L", "R"):
        on_arm = labels.on_arm[s]
        arm |= on_arm
        S, E, W = H[idx[f"upperarm01.{s}"]], H[idx[f"lowerarm01.{s}"]], H[idx[f"wrist.{s}"]]
        points = np.flatnonzero(on_arm)  # positions along the arm only where a sleeve may be
        t_upper = _along(P[points], S, E)
        if look.long_sleeves:
            covered = (t_upper < 1.0) | (_along(P[points], E, W) < 0.93)
        else:
            covered = t_upper < (0.55 if look.top == "shirt" else 0.7)
        sleeve[points[covered]] = True
    torso = body & ~arm & (P[:, 2] >= waist) & (P[:, 2] < neck_z)
    legs = body & ~arm & (P[:, 2] < waist)
    knee = {s: H[idx[f"lowerleg01.{s}"]] for s in ("L", "R")}
    hip_z = float(H[idx["upperleg01.R"]][2])
    knee_z = float((knee["L"][2] + knee["R"][2]) / 2)
    if look.bottom == "trousers":
        bottom = legs
    elif look.bottom == "shorts":
        bottom = legs & (P[:, 2] > knee_z + 0.35 * (hip_z - knee_z))
    else:  # skirt: the hips and thighs to just above the knee (a shell lifted off the thighs below)
        bottom = legs & (P[:, 2] > knee_z + 0.1 * (hip_z - knee_z))
    region[torso] = REGIONS.index("top")
    region[sleeve] = REGIONS.index("sleeve")
    region[bottom] = REGIONS.index("bottom")
    return _colour(look, region, hip_z, knee_z, P, labels.hands)


def _colour(look: Appearance, region: np.ndarray, hip_z: float, knee_z: float, P: np.ndarray, hands: HandMap) -> Dressed:
    V = len(P)
    seed = look.variation_seed
    skin = np.asarray(look.skin_color)
    r = {name: region == i for i, name in enumerate(REGIONS)}
    garment = r["top"] | r["sleeve"] | r["bottom"]
    bare = ~(garment | r["brow"] | r["lips"] | r["sclera"] | r["iris"] | r["pupil"] | r["inner"] | r["shoe"])
    if look.hair_style != "bald":
        bare &= ~r["scalp"]
    # the skin's noise only where some colour comes from it (the regions below replace the others'), the
    # fine noise also on the garments; a vertex's noise does not depend on which others are computed
    noise = _noise_at(P, bare, seed, 0.09)
    fine = _noise_at(P, bare | garment, seed + 1, 0.015, 8)
    colors = skin[None, :] * (1.0 + 0.05 * noise + 0.025 * fine)[:, None]
    redness = np.clip(_noise_at(P, bare, seed + 2, 0.05), 0, None)[:, None] * np.array([0.03, -0.015, -0.02])
    colors = colors + redness * (skin.mean() + 0.2)
    colors = _hand_colours(look, hands, colors, P)
    hair = np.asarray(look.hair_color)
    if look.hair_style == "bald":
        colors[r["scalp"]] *= 0.97
    else:
        strands = 1.0 + 0.10 * _smooth_noise(P[r["scalp"]] * [1, 1, 0.25], seed + 3, 0.006, 10)
        colors[r["scalp"]] = hair[None, :] * strands[:, None]
    colors[r["brow"]] = 0.6 * hair + 0.4 * skin * 0.5
    colors[r["lips"]] = skin * np.array([0.92, 0.70, 0.70])
    colors[r["sclera"]] = (0.93, 0.92, 0.88)
    colors[r["iris"]] = look.eye_color
    colors[r["pupil"]] = (0.02, 0.02, 0.02)
    colors[r["inner"]] = skin * np.array([0.55, 0.32, 0.32])
    colors[r["shoe"]] = look.shoe_color
    for name, g in (("top", look.top_garment), ("sleeve", look.top_garment), ("bottom", look.bottom_garment)):
        m = r[name]
        if m.any():
            colors[m] = _pattern(g, P[m], seed + 4) * (1.0 + 0.03 * fine[m])[:, None]
    offsets = np.zeros(V)
    offsets[r["scalp"]] = _HAIR_THICKNESS[look.hair_style]
    cloth = 0.012 if look.top == "jacket" else 0.004
    offsets[r["top"] | r["sleeve"]] = cloth
    offsets[r["bottom"]] = 0.005
    if look.bottom == "skirt":  # the skirt flares: further off the body the lower it hangs
        m = r["bottom"] & (P[:, 2] < hip_z)
        offsets[m] = 0.006 + 0.06 * np.clip((hip_z - P[m, 2]) / (hip_z - knee_z), 0, 1)
    offsets[r["shoe"]] = 0.006
    return Dressed(np.clip(colors, 0.0, 1.0), offsets, region)
