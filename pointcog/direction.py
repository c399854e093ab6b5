"""Pointing direction from the 3D hand segment (thesis section 2.3.4), plus better methods.

Methods (``DirectionConfig.method``):

- ``"thesis"``: section 2.3.4 on the thesis's segment (pointcog.segment.THESIS), step by step in
  :func:`_thesis`: covariance of the hand segment, eigenvectors v0, v1, v2 (decreasing eigenvalues).
  Along v1, between the two outermost planes holding data, N1 equidistant planes (separation
  delta_v1 = extent / (N1 + 1), interior planes only); a point is in a plane's neighbourhood when
  its distance is below delta_v1 / sigma1; the densest neighbourhood is H1. The same along v2
  inside H1 with N2, sigma2 gives H2, the pointing part; v_pd is the principal axis of H2, its
  end chosen by the thesis's human-centre rule (below). Where the text allows more than one
  reading, :class:`ThesisReading` (``DirectionConfig.thesis.reading``) switches it; the default is the
  text's reading, and where the text is silent the one Figures 2.6-2.7 support
  (benchmarks/thesis_ablation.py measures every alternative).
- ``"pca"``: the principal axis v0 of the whole hand segment.
- ``"arm-axis"`` (ours): the segment continues out of the hand box into the wrist and
  forearm (HandSegment.arm_points); the direction is from the centroid of those arm points
  to the centroid of the hand segment. It uses a 20-40 cm baseline instead of a noisy
  8 cm finger, and its sign comes from the arm (the finger is the end away from the arm),
  not from the human centre. With fewer than ``min_arm_points`` arm points it falls back
  to ``"tip-line"``: an iteratively reweighted (Tukey) line through the points within
  ``tip_line.length`` of the outermost points along the signed v0.
- ``"finger"`` (ours): the index finger itself. The arm axis above gives the rough
  direction and the sign; the fingertip is the mean of the outermost ``tip_share`` of the hand
  points along it. Every line from the tip through a hand point ``finger.search_min`` to
  ``finger.search`` metres behind it (within ``finger.cone_deg`` of the arm axis, at most
  ``finger.candidates`` of them) is scored by the hand points inside a cylinder of radius
  ``finger.radius`` reaching ``finger.search`` behind the tip; the best line is refined by PCA
  of its inliers (``finger.refine`` rounds). A finger is thin: over the first ``finger.check``
  metres behind the tip, the ring from the radius out to ``finger.ring`` radii may hold at most
  ``finger.max_ring`` times the points inside the cylinder (at least 5), and the finger may leave
  the arm axis by at most ``finger.gate_deg`` (wrist deviation). When that fails and the arm is
  weak (fewer than ``finger.other_end_arm`` points: often stray pixels just outside the box at
  the finger's end), a finger at the other end of the hand with a ring share of at most
  ``finger.other_end`` is taken instead (the arm was at the wrong end; 0 turns this off).
  Otherwise (the finger hidden behind the fist or foreshortened, or missing from the depth) the
  arm axis is the answer (the far band mostly falls back to it).
- ``"finger+"`` (ours, the best geometric one): ``"finger"`` plus the colour image where the depth shows no finger (the
  far band mostly: the finger is 2-3 px wide, its depth is noise or missing). Skin is the hand
  segment's colour (chromaticity and log brightness within ``image.colour`` robust scales) in the
  hand box grown by ``image.grow``, not more than ``image.depth_gate`` behind the hand, connected
  to the segment's pixels. The same tip-and-cylinder search as above runs on those pixels in 2D
  (lengths turned into pixels at the tip's depth), with the same thinness test
  (``image.max_ring``); the arm axis is then turned into the plane through the camera centre and
  the finger's image line (its component across that plane dropped), when that turns it by at most
  ``image.gate_deg`` and the arm axis is not (nearly) along the line of sight
  (``image.foreshortening``). The depth keeps the out-of-image-plane part (mid and close hands
  show the finger over the palm). When no thin finger shows either, the same turn uses the image line from the
  skin's centroid to its tip (the mean of the outermost ``plus.hand_line_share`` of the skin pixels along
  the arm axis's image direction; at most ``plus.hand_line_gate_deg``), the result averaged with the arm
  axis, the hand line weighted 1 / (1 + (z / ``plus.hand_line_depth``) ** ``plus.hand_line_power``) at the
  hand's depth z: a finger pointing largely along the line of sight is too short in the image for
  the thin-finger test but still pulls the hand's tip its way, and at range the tip is a few noisy
  pixels.
  Also: the finger may leave the arm axis by up to ``plus.gate_deg`` (45: wrist deviation up to
  20 deg each way plus the arm axis's own error, which aims at the hand's centroid); with a weak arm, both ends of the
  principal axis are tried for a thin finger too (a few
  stray arm pixels give an axis across the hand), and a depth finger found with a strong arm is
  averaged with the arm axis, the finger's weight 1 / (1 + (z / ``plus.blend_depth``) **
  ``plus.blend_power``) at the hand's depth z (the finger's depth noise grows as z^2, the arm
  axis's wrist-deviation error does not). A depth finger's direction (blended or not) is then turned
  into the plane of the colour image's thin finger line found from its tip, where there is one and the
  turn is at most ``image.refine_gate_deg`` (the depth line mixes the finger's width and edge pixels
  with its axis; the colour line is the finger's own; a larger gate lets a far hand's noisy colour line
  pull the answer off).
  Without a colour image (HandSegment.rgb None) the colour steps (image finger, hand line,
  refinement, skin sign) are skipped. Last, the answer is turned towards the camera by ``plus.tilt_bias_deg`` +
  ``plus.tilt_bias_z2`` * z^2 degrees, its image direction kept (:func:`_untilt`): the depth sees the front
  surface of a tapering finger and hand, and at range the thin parts' edge pixels read far, so every
  depth-based line tilts away from the camera, more at range. Before that, with a weak arm (fewer than ``finger.other_end_arm``
  points, so that the end is a guess) the answer is flipped when in the image it points from the
  fingertip back into the skin connected to the segment (:func:`_skin_sign`): a hand whose depth holds
  only the finger still shows its fist in colour.

- ``"learned"`` (ours): a small network on two RGB-D views of the hand (fingers; hand, wrist and forearm)
  from a virtual camera turned onto the hand box, giving a unit direction and a von Mises-Fisher
  concentration (pointcog.direction_net; model ``direction.onnx``, trained by ``pointcog train direction``).
- ``"fused"`` (ours, the best; the pipeline's default): ``"learned"`` and ``"finger+"`` combined by their concentrations (the product of the
  two vMF densities; the geometry's concentration per depth band and the gate past which the net stands
  alone are fitted with the model).
- ``"landmarks"`` (optional, the realism extra): MediaPipe Hands' index finger, MCP to tip, lifted with depth
  (pointcog.realism.landmark_direction), the published landmark baseline; not in METHODS (run when asked).

Sign (all methods but arm-axis and finger, thesis rule): the end of the line is the pointing side when the vector
from the hand centre to that end makes a positive dot product (angle below 90 deg) with the
vector from the human centre to the hand centre. Without a human centre, the end that sticks
out further from the hand centre (the finger) is taken.

Origin: deterministic (the thesis picks a random H2 point): the pointing-part point
furthest along the direction, i.e. the fingertip end.
p1 / p2 (used by target selection, thesis Algorithm 1: "two outermost hand points in the
pointing direction"): the projections onto the estimated line of the hand segment's
outermost point along the direction (p1, the tip end) and its innermost point (p2, the
wrist end); p1 - p2 is parallel to the direction and p1 is nearer the target.

The dev-set figures behind each step of ``finger``/``finger+`` are in docs/experiment-log.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal, NamedTuple

import cv2
import numpy as np

from pointcog.segment import HandSegment, box_pixels
from pointcog.stage import StageResult, Stopwatch
from pointcog.types import Intrinsics, Ray, RGBDFrame

METHODS = ("thesis", "pca", "arm-axis", "finger", "finger+", "learned", "fused")
#: Methods that run the shipped direction net (pointcog.direction_net; model "direction").
LEARNED = ("learned", "fused")
#: Optional methods, run only when asked for: "landmarks" needs the realism extra (mediapipe).
EXTRA_METHODS = ("landmarks",)


@dataclass(frozen=True)
class ThesisReading:
    """How method "thesis" reads what section 2.3.4 leaves open (:func:`_thesis`); the defaults are the text's.

    planes: where a search's N planes lie between the two outermost planes holding data: "interior" (N planes
    strictly between them, delta = extent / (N + 1): Figure 2.6, "Planes Passing Through Hand") or "span"
    (the two outermost planes among the N, delta = extent / (N - 1); N = 1: the middle plane).
    width: "distance" (the text: a point is in a plane's neighbourhood when its distance to it is below
    delta / sigma) or "slab" (the neighbourhood is a slab delta / sigma wide: distance below delta / (2 sigma)).
    search: "sequential" (the text: the v2 planes are searched among H1's points, "considering now the set of
    points H1") or "independent" (both searches on the whole segment, H2 the intersection of the two densest
    neighbourhoods, as Figure 2.6's "intersection (blue points) of these neighborhoods" could be read).
    axis: "principal" (the text: "the orientation of these points", H2's principal axis) or "offset" (from the
    hand centre to H2's centroid: where the pointing part sits in the hand).
    sign: which end of the line points: "human" (the text, "We used human detection": the end whose vector from
    the hand centre makes a positive angle with the vector from the human centre to the hand centre), "part"
    (the end towards H2 from the hand centre), "arm" (away from the forearm, HandSegment.arm_points; "human"
    with fewer than ``min_arm_points``) or "extent" (the end where the segment reaches further from the hand
    centre: the finger sticks out; what "human" does without a human centre, which the text does not cover).
    """

    planes: Literal["interior", "span"] = "interior"
    width: Literal["distance", "slab"] = "distance"
    search: Literal["sequential", "independent"] = "sequential"
    axis: Literal["principal", "offset"] = "principal"
    sign: Literal["human", "part", "arm", "extent"] = "human"

    def __post_init__(self) -> None:
        for name, allowed in _THESIS_CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"ThesisReading.{name} must be one of {allowed}, got {getattr(self, name)!r}")


_THESIS_CHOICES: dict[str, tuple[str, ...]] = {
    "planes": ("interior", "span"),
    "width": ("distance", "slab"),
    "search": ("sequential", "independent"),
    "axis": ("principal", "offset"),
    "sign": ("human", "part", "arm", "extent"),
}


@dataclass(frozen=True)
class ThesisConfig:
    """Method "thesis": Table 2.2's plane searches (n1 planes, sigma1 for the hand's main axis; n2, sigma2 for
    the pointing part) and the readings of section 2.3.4 that the text leaves open (:class:`ThesisReading`).

    n1 = 3, n2 = 2 as Table 2.2 gives them. Table 2.8's caption orders its rows "(N2, sigma2), (N1, sigma1)",
    which would make its first row (3,2),(2,2) N2 = 3, N1 = 2; but that row is Table 2.7's result with "the
    parameter settings ... as given in Table 2.2", so the caption's order is read as a slip (the ablation runs
    both)."""

    n1: int = 3
    sigma1: float = 2.0
    n2: int = 2
    sigma2: float = 2.0
    reading: ThesisReading = ThesisReading()

    def __post_init__(self) -> None:
        if self.n1 < 1 or self.n2 < 1 or self.sigma1 <= 0 or self.sigma2 <= 0:
            raise ValueError("ThesisConfig needs n1, n2 >= 1 and sigma1, sigma2 > 0")


@dataclass(frozen=True)
class TipLineConfig:
    """Method "tip-line" (also the arm axis's fallback): points up to ``length`` m behind the fingertip (along
    the rough axis) are the pointing part, fitted with a Tukey IRLS line (``irls_iters`` rounds, scale
    ``irls_scale`` m)."""

    length: float = 0.08
    irls_iters: int = 5
    irls_scale: float = 0.015


@dataclass(frozen=True)
class FingerConfig:
    """Method "finger", and the depth finger of "finger+": the tip-and-cylinder search, the thinness test and
    the other end (the module docstring says what each does; lengths in m, angles in degrees), set on the dev
    sets (seeds 404, 606)."""

    search: float = 0.05
    search_min: float = 0.025
    radius: float = 0.012
    cone_deg: float = 60.0
    candidates: int = 96
    refine: int = 2
    check: float = 0.035
    ring: float = 2.5
    max_ring: float = 0.5
    gate_deg: float = 35.0
    other_end: float = 0.2
    other_end_arm: int = 30


@dataclass(frozen=True)
class ImageFingerConfig:
    """Method "finger+": the skin and the thin finger in the colour image, and the turn of a depth finger into
    its plane (``refine_gate_deg``) (module docstring; lengths in m at the fingertip's depth, angles in degrees),
    set on the dev sets (seeds 404, 606, 707)."""

    grow: float = 0.1
    colour: float = 2.5
    depth_gate: float = 0.1
    search_min: float = 0.02
    search: float = 0.06
    radius: float = 0.008
    min_radius_px: float = 0.9
    cone_deg: float = 50.0
    ring: float = 2.5
    max_ring: float = 0.7
    foreshortening: float = 0.3
    gate_deg: float = 25.0
    refine_gate_deg: float = 15.0


@dataclass(frozen=True)
class FingerPlusConfig:
    """Method "finger+" beyond the two fingers (module docstring), set on the dev sets (seeds 404, 606, 707):
    the depth finger may leave the arm axis by ``gate_deg`` and is blended with it by depth
    (``blend_depth``, ``blend_power``); the hand line (``hand_line_*``); the tilt correction towards the
    camera (``tilt_bias_deg``, ``tilt_bias_z2``); the skin sign with a weak arm (``skin_sign_*``)."""

    gate_deg: float = 45.0
    blend_depth: float = 2.75
    blend_power: float = 4.0
    hand_line_depth: float = 2.5
    hand_line_share: float = 0.01
    hand_line_gate_deg: float = 30.0
    hand_line_power: float = 2.0
    tilt_bias_deg: float = 1.25
    tilt_bias_z2: float = 0.2
    skin_sign_min: float = 0.03
    skin_sign_cos: float = -0.5


@dataclass(frozen=True)
class LearnedConfig:
    """Methods "learned" and "fused": the models folder holding direction.onnx (None: the shipped one)."""

    models: str | None = None


@dataclass(frozen=True)
class FusedConfig:
    """Method "fused": the angle between net and geometry past which the net's answer is kept alone (None: the
    value fitted with the model)."""

    gate_deg: float | None = None


@dataclass(frozen=True)
class DirectionConfig:
    """The direction stage's method and each method's settings, one nested config per method (the thesis's
    Table 2.2 defaults for "thesis"; the rest is ours).

    min_points: fewer segment points than this -> found=False. min_arm_points: fewer forearm points than this
    and the methods that read the arm do without it. tip_share: share of the points, outermost along the
    axis, averaged into the fingertip ("tip-line", "finger", "finger+").
    """

    method: str = "thesis"  # one of METHODS, or "tip-line" (arm-axis's fallback, on its own)
    min_points: int = 5
    min_arm_points: int = 5
    tip_share: float = 0.03
    thesis: ThesisConfig = ThesisConfig()
    tip_line: TipLineConfig = TipLineConfig()
    finger: FingerConfig = FingerConfig()
    plus: FingerPlusConfig = FingerPlusConfig()
    image: ImageFingerConfig = ImageFingerConfig()
    learned: LearnedConfig = LearnedConfig()
    fused: FusedConfig = FusedConfig()

    def __post_init__(self) -> None:
        if self.method not in METHODS + EXTRA_METHODS + ("tip-line",):
            raise ValueError(f"DirectionConfig.method must be one of {METHODS + EXTRA_METHODS}, got {self.method!r}")


@dataclass(frozen=True, kw_only=True)
class PointingDirection(StageResult):
    """The pointing ray (camera frame, direction away from the body) and the points behind it."""

    ray: Ray | None = None
    pointing_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    p1: np.ndarray | None = None
    p2: np.ndarray | None = None
    method: str = ""


def human_center(frame: RGBDFrame, human_box, min_range: float = 0.5, max_range: float = 5.0) -> np.ndarray | None:
    """3D human centre (camera frame): the human box's centre pixel back-projected at the
    median valid depth of the box's central half (width and height), where the body is
    rather than the background beside the arm. None when the box is outside the image or
    holds no valid depth."""
    if human_box is None:
        return None
    h, w = frame.depth.shape
    win = box_pixels(human_box, h, w)
    if win is None:
        return None
    x0, y0, x1, y1 = win
    qx, qy = (x1 - x0) // 4, (y1 - y0) // 4
    z = frame.depth[y0 + qy : y1 - qy, x0 + qx : x1 - qx]
    ok = np.isfinite(z) & (z >= min_range) & (z <= max_range)
    if not ok.any():
        z = frame.depth[y0:y1, x0:x1]
        ok = np.isfinite(z) & (z >= min_range) & (z <= max_range)
        if not ok.any():
            return None
    zc = float(np.median(z[ok]))
    u, v = 0.5 * (x0 + x1 - 1), 0.5 * (y0 + y1 - 1)
    k = frame.intrinsics
    return np.array([(u - k.cx) / k.fx * zc, (v - k.cy) / k.fy * zc, zc])


# --------------------------------------------------------------------------- geometry helpers


def _axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, eigenvalues (decreasing) and eigenvectors (columns v0, v1, v2) of the covariance."""
    c = points.mean(axis=0)
    q = points - c
    cov = q.T @ q / max(len(points) - 1, 1)
    vals, vecs = np.linalg.eigh(cov)
    order = np.argsort(vals)[::-1]
    return c, vals[order], vecs[:, order]


def _plane_offsets(s: np.ndarray, n: int, planes: str) -> tuple[np.ndarray, float]:
    """Offsets along the normal of a search's n equidistant planes and their separation delta (ThesisReading.planes)."""
    lo, hi = float(s.min()), float(s.max())
    if planes == "span":
        if n == 1:
            return np.array([0.5 * (lo + hi)]), hi - lo
        delta = (hi - lo) / (n - 1)
        return lo + delta * np.arange(n), delta
    delta = (hi - lo) / (n + 1)
    return lo + delta * np.arange(1, n + 1), delta


def _densest_plane(
    points: np.ndarray, normal: np.ndarray, n: int, sigma: float, planes: str = "interior", width: str = "distance"
) -> np.ndarray:
    """Boolean mask of the neighbourhood of the densest of n equidistant planes (normal ``normal``) between the two
    outermost planes holding data ("the plane with the largest neighborhood cardinality"; a tie goes to the first
    along ``normal``). A point is in a plane's neighbourhood when its distance is below delta / sigma ("distance",
    the text) or delta / (2 sigma) ("slab"); planes: ThesisReading.planes."""
    s = points @ normal
    if float(s.max() - s.min()) <= 0:
        return np.ones(len(points), dtype=bool)
    at, delta = _plane_offsets(s, n, planes)
    near = np.abs(s[None, :] - at[:, None]) < (delta / sigma if width == "distance" else 0.5 * delta / sigma)
    return near[int(np.argmax(near.sum(axis=1)))]


def _principal(points: np.ndarray) -> np.ndarray | None:
    if len(points) < 2:
        return None
    _, vals, vecs = _axes(points)
    if not np.isfinite(vals).all() or vals[0] <= 1e-12:
        return None
    return vecs[:, 0]


def _irls_line(points: np.ndarray, weights0: np.ndarray | None, iters: int, scale: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Weighted PCA line (centre, unit direction) with Tukey biweights on the distance to the line."""
    w = np.ones(len(points)) if weights0 is None else weights0.astype(float)
    c = d = None
    for _ in range(max(1, iters)):
        if w.sum() <= 1e-9:
            break
        c = (w[:, None] * points).sum(axis=0) / w.sum()
        q = points - c
        cov = (w[:, None] * q).T @ q / w.sum()
        vals, vecs = np.linalg.eigh(cov)
        d = vecs[:, np.argmax(vals)]
        r = np.linalg.norm(q - np.outer(q @ d, d), axis=1)
        u = np.clip(r / (4.685 * scale), 0, 1)
        w = (1 - u * u) ** 2 * (1.0 if weights0 is None else weights0)
    if c is None or d is None:
        return None
    return c, d


def _sign(direction: np.ndarray, points: np.ndarray, human: np.ndarray | None) -> np.ndarray:
    """Orient ``direction`` by the thesis rule (section 2.3.4, last paragraph: "If the vector from hand center to
    one end of the line makes a positive angle with the vector from human center to hand center, then the
    corresponding end of the line is taken as pointing side"). The hand centre is the segment's centroid, the
    line's ends are its outermost points along ``direction``; of the two ends the one whose vector has the larger
    component along (hand centre - human centre) is taken, which is the end with the positive one, and still an
    answer where the line passes beside the hand centre and both (or neither) are positive. Without a human
    centre: the end that sticks out further from the hand centre (the finger)."""
    c = points.mean(axis=0)
    s = (points - c) @ direction
    ends = (c + s.max() * direction, c + s.min() * direction)
    if human is not None and np.all(np.isfinite(human)):
        out = c - human
        if np.linalg.norm(out) > 1e-9:
            return direction if float((ends[0] - c) @ out) >= float((ends[1] - c) @ out) else -direction
    return direction if s.max() >= -s.min() else -direction


# --------------------------------------------------------------------------- methods


def _thesis(
    points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, arm: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray] | None:
    """Section 2.3.4 on the hand segment ``points``; (v_pd, H2). Each step, and what it reads (cfg.thesis.reading):

    1. Hand segment: the caller's (2.3.3; pointcog.segment.THESIS by default), every point of it, unweighted.
    2. Covariance: "the covariance matrix Sigma is constructed" of the segment's 3D points (about their centroid);
       v0, v1, v2 its eigenvectors by decreasing eigenvalue ("|lambda0| > |lambda1| > |lambda2|").
    3. Planes normal to v1: N1 equidistant planes between "the two outermost planes in the v1 direction containing
       hand segment data", the point set H1 the densest neighbourhood (:func:`_densest_plane`; reading.planes,
       reading.width). Interior planes by default: Figure 2.6's planes pass through the hand.
    4. Planes normal to v2 (the segment's v2): "the process is repeated for the v2 direction - considering now the
       set of points H1", between H1's own outermost planes (reading.search). H2 with fewer than 3 points: H1,
       then the whole segment, stand in (no pointing part to read).
    5. v_pd: "The orientation of these points", H2's principal axis (reading.axis).
    6. Sign: "We used human detection to solve this issue" (:func:`_sign`; reading.sign, :func:`_thesis_sign`).
    7. o_pd: "selected randomly from H2"; :func:`run` takes, as for every method, the H2 point furthest along
       v_pd: a point of H2 (the line is the same), deterministic, at the fingertip end where target selection's
       Algorithm 1 ("two outermost hand points in the pointing direction") starts.
    """
    r = cfg.thesis.reading
    _, _, vecs = _axes(points)
    m1 = _densest_plane(points, vecs[:, 1], cfg.thesis.n1, cfg.thesis.sigma1, r.planes, r.width)
    h1 = points[m1]
    if r.search == "independent":
        h2 = points[m1 & _densest_plane(points, vecs[:, 2], cfg.thesis.n2, cfg.thesis.sigma2, r.planes, r.width)]
    else:
        h2 = h1[_densest_plane(h1, vecs[:, 2], cfg.thesis.n2, cfg.thesis.sigma2, r.planes, r.width)] if len(h1) >= 2 else h1
    part = h2 if len(h2) >= 3 else (h1 if len(h1) >= 3 else points)
    d = _principal(part)
    if r.axis == "offset":
        off = part.mean(axis=0) - points.mean(axis=0)
        d = off / np.linalg.norm(off) if np.linalg.norm(off) > 1e-9 else d
    if d is None:
        return None
    return _thesis_sign(d, points, part, human, arm, r.sign, cfg.min_arm_points), part


def _thesis_sign(
    d: np.ndarray, points: np.ndarray, part: np.ndarray, human: np.ndarray | None, arm: np.ndarray | None, rule: str, min_arm: int
) -> np.ndarray:
    """``d`` or ``-d`` by ThesisReading.sign: "human" (the thesis, :func:`_sign`), "part" (towards H2's centroid from
    the hand centre), "arm" (away from the arm points' centroid; "human" with fewer than ``min_arm``) or "extent"
    (the end the segment reaches further along). A reference vector of (nearly) zero length falls back to "human"."""
    c = points.mean(axis=0)
    if rule == "extent":
        return _sign(d, points, None)
    if rule == "part":
        ref = part.mean(axis=0) - c
    elif rule == "arm" and arm is not None and len(arm) >= max(min_arm, 1):
        ref = c - arm.mean(axis=0)
    else:
        return _sign(d, points, human)
    if float(np.linalg.norm(ref)) <= 1e-9:
        return _sign(d, points, human)
    return d if float(d @ ref) >= 0 else -d


def _segment_arm(segment: HandSegment) -> np.ndarray:
    """The segment's finite arm points (in front of the camera), (n, 3)."""
    arm = np.asarray(getattr(segment, "arm_points", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    return arm[np.all(np.isfinite(arm), axis=1) & (arm[:, 2] > 0)]


def _pca(points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig) -> tuple[np.ndarray, np.ndarray] | None:
    d = _principal(points)
    if d is None:
        return None
    return _sign(d, points, human), points


def _tip_line(points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig) -> tuple[np.ndarray, np.ndarray] | None:
    a = _principal(points)
    if a is None:
        return None
    a = _sign(a, points, human)
    s = points @ a
    k = max(1, int(math.ceil(cfg.tip_share * len(points))))
    tip_s = float(np.mean(np.sort(s)[-k:]))
    part_mask = s >= tip_s - cfg.tip_line.length
    part = points[part_mask]
    if len(part) < 3:
        return a, points
    fit = _irls_line(part, None, cfg.tip_line.irls_iters, cfg.tip_line.irls_scale)
    if fit is None:
        return a, points
    d = fit[1]
    d = d if float(d @ a) >= 0 else -d
    return d, part


def _arm_axis(points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, arm: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    if len(arm) >= cfg.min_arm_points:
        d = points.mean(axis=0) - arm.mean(axis=0)
        n = float(np.linalg.norm(d))
        if n > 1e-6:
            return d / n, points
    return _tip_line(points, human, cfg)


def _candidate_directions(cand: np.ndarray, axis: np.ndarray, cone_deg: float, n_max: int) -> np.ndarray | None:
    """Unit directions from the tip back to each candidate offset (tip-relative) that lie within
    ``cone_deg`` of ``axis``, at most ``n_max`` picked evenly; None when there are none (3D or 2D)."""
    if len(cand) == 0:
        return None
    dirs = -cand / np.linalg.norm(cand, axis=1, keepdims=True)
    dirs = dirs[dirs @ axis > math.cos(math.radians(cone_deg))]
    if len(dirs) == 0:
        return None
    if len(dirs) > n_max:
        dirs = dirs[np.linspace(0, len(dirs) - 1, n_max).astype(np.int64)]
    return dirs


def _finger_line(points: np.ndarray, a: np.ndarray, cfg: DirectionConfig) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The finger from the tip at the ``a`` end of the hand (module docstring): (direction, its
    inlier points, ring / inside share), or None when no thin line within the gate leaves the tip."""
    s = points @ a
    k = max(3, int(math.ceil(cfg.tip_share * len(points))))
    tip = points[np.argpartition(s, len(s) - k)[-k:]].mean(axis=0)
    q = points - tip
    dist = np.linalg.norm(q, axis=1)
    near = q[dist <= cfg.finger.search]
    dirs = _candidate_directions(
        q[(dist >= cfg.finger.search_min) & (dist <= cfg.finger.search)], a, cfg.finger.cone_deg, cfg.finger.candidates
    )
    if dirs is None:
        return None
    r2 = cfg.finger.radius**2
    sq = (near * near).sum(axis=1)

    def cylinder(t: np.ndarray, lat2: np.ndarray, length: float, rad2: float) -> np.ndarray:
        return (t > -0.005) & (t < length) & (lat2 < rad2)

    t = -(near @ dirs.T)  # (n, m): how far behind the tip, along each candidate line
    d = dirs[int(np.argmax(cylinder(t, sq[:, None] - t * t, cfg.finger.search, r2).sum(axis=0)))]
    for _ in range(cfg.finger.refine):
        tt = -(near @ d)
        sel = cylinder(tt, sq - tt * tt, cfg.finger.search, r2)
        if sel.sum() < 5:
            break
        nd = _principal(near[sel])
        if nd is None:
            break
        d = nd if float(nd @ a) >= 0 else -nd
    tt = -(near @ d)
    lat2 = sq - tt * tt
    inner = int(cylinder(tt, lat2, cfg.finger.check, r2).sum())
    ring = int((cylinder(tt, lat2, cfg.finger.check, (cfg.finger.ring**2) * r2) & (lat2 >= r2)).sum())
    angle = math.degrees(math.acos(float(np.clip(d @ a, -1.0, 1.0))))
    if inner < 5 or ring > cfg.finger.max_ring * inner or angle > cfg.finger.gate_deg:
        return None
    return d, near[cylinder(tt, lat2, cfg.finger.search, r2)] + tip, ring / inner


def _finger(
    points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, arm: np.ndarray, pca_ends: bool = False
) -> tuple[np.ndarray, np.ndarray] | None:
    rough = _arm_axis(points, human, cfg, arm)
    if rough is None:
        return None
    a = rough[0] / np.linalg.norm(rough[0])
    found = _finger_line(points, a, cfg)
    if found is None and cfg.finger.other_end > 0 and len(arm) < cfg.finger.other_end_arm:
        # No finger at the end away from the "arm": the arm may be at the wrong end (a few stray
        # pixels outside the box, the other arm); a clearly thin finger at the other end wins.
        # pca_ends ("finger+"): a few stray arm pixels may also give an axis across the hand, so both
        # ends of the hand's principal axis are tried too; the thinnest finger wins.
        ends = [-a]
        if pca_ends:
            v0 = _principal(points)
            if v0 is not None:
                ends += [v0, -v0]
        for e in ends:
            other = _finger_line(points, e, cfg)
            if other is not None and other[2] <= cfg.finger.other_end and (found is None or other[2] < found[2]):
                found = other
    return rough if found is None else found[:2]


def _skin_pixels(seg: HandSegment, pts: np.ndarray, cfg: DirectionConfig) -> np.ndarray | None:
    """(n, 2) pixel coordinates (u, v) of the skin connected to the hand segment's pixels in the hand box
    grown by ``image.grow`` (module docstring, "finger+"); None without a colour image or when fewer than
    5 segment pixels lie in the box."""
    rgb, dep, k, box = seg.rgb, seg.depth, seg.intrinsics, seg.box
    pix = np.asarray(seg.pixels)
    if rgb is None or dep is None or k is None or box is None or len(pix) != len(pts):
        return None
    h, w = dep.shape
    x0, y0, x1, y1 = box
    mx, my = int(cfg.image.grow * (x1 - x0)) + 1, int(cfg.image.grow * (y1 - y0)) + 1
    bx0, by0, bx1, by1 = max(0, x0 - mx), max(0, y0 - my), min(w, x1 + mx), min(h, y1 + my)
    c = rgb[by0:by1, bx0:bx1].astype(np.float32)
    z = dep[by0:by1, bx0:bx1]
    tot = c.sum(axis=-1) + 1.0
    feat = np.stack([c[..., 0] / tot, c[..., 1] / tot, np.log(tot)], axis=-1)
    pu, pv = pix[:, 0] - bx0, pix[:, 1] - by0
    inside = (pu >= 0) & (pu < bx1 - bx0) & (pv >= 0) & (pv < by1 - by0)
    if inside.sum() < 5:
        return None
    pu, pv = pu[inside], pv[inside]
    # Skin: the hand segment's colour (chromaticity and log brightness, robust scale), not far behind the hand.
    f = feat[pv, pu]
    med = np.median(f, axis=0)
    scale = np.median(np.abs(f - med), axis=0) * 1.4826 + np.array([0.004, 0.004, 0.05], dtype=np.float32)
    zh = float(np.median(pts[:, 2]))
    skin = (np.abs((feat - med) / scale).max(axis=-1) < cfg.image.colour) & ~((z > 0) & (z > zh + cfg.image.depth_gate))
    skin[pv, pu] = True
    _, lab = cv2.connectedComponents(skin.view(np.uint8), connectivity=8)
    lv, lu = np.nonzero(lab == np.bincount(lab[pv, pu]).argmax())
    return np.stack([lu + bx0, lv + by0], axis=1).astype(np.float64)


def _finger_image(seg: HandSegment, pts: np.ndarray, a: np.ndarray, cfg: DirectionConfig, skin: np.ndarray) -> np.ndarray | None:
    """The 3D direction ``a`` turned into the plane of the finger seen in the colour image (method
    "finger+", module docstring), or None when the image shows no thin finger or a correction beyond
    ``image.gate_deg``. Lengths in m are turned into pixels at the fingertip's depth. ``skin``: the
    :func:`_skin_pixels` of the segment."""
    k = seg.intrinsics
    if k is None:
        return None
    s = pts @ a
    n_tip = max(3, int(math.ceil(cfg.tip_share * len(pts))))
    tip3 = pts[np.argpartition(s, len(s) - n_tip)[-n_tip:]].mean(axis=0)
    if tip3[2] <= 1e-3:
        return None
    ppm = k.fx / float(tip3[2])  # pixels per metre at the tip
    e2 = np.diff(k.project(np.stack([tip3, tip3 + 0.05 * a])), axis=0)[0] if tip3[2] + 0.05 * a[2] > 1e-3 else np.zeros(2)
    if np.linalg.norm(e2) < cfg.image.foreshortening * 0.05 * ppm:
        return None  # the finger points (nearly) along the line of sight: the image says little
    g = e2 / np.linalg.norm(e2)
    sp = skin @ g
    tip = skin[sp >= sp.max() - 1.0].mean(axis=0)
    q = skin - tip
    dist = np.linalg.norm(q, axis=1)
    dmin, dmax = cfg.image.search_min * ppm, cfg.image.search * ppm
    rad = max(cfg.image.min_radius_px, cfg.image.radius * ppm)
    dirs = _candidate_directions(q[(dist >= dmin) & (dist <= dmax)], g, cfg.image.cone_deg, cfg.finger.candidates)
    if dirs is None:
        return None
    near = q[dist <= dmax]
    if len(near) > 1500:  # a close hand: every k-th pixel is plenty
        near = near[:: int(math.ceil(len(near) / 1500))]
    t = -(near @ dirs.T)
    lat = np.abs(near @ np.stack([-dirs[:, 1], dirs[:, 0]], axis=1).T)
    d = dirs[int(np.argmax(((t > -0.5) & (t < dmax) & (lat < rad)).sum(axis=0)))]
    for _ in range(cfg.finger.refine):
        tt, ll = -(near @ d), np.abs(near @ np.array([-d[1], d[0]]))
        sel = (tt > -0.5) & (tt < dmax) & (ll < rad)
        if sel.sum() < 3:
            break
        vals, vecs = np.linalg.eigh(np.cov(near[sel].T))
        nd = vecs[:, int(np.argmax(vals))]
        d = nd if float(nd @ d) >= 0 else -nd
    tt, ll = -(near @ d), np.abs(near @ np.array([-d[1], d[0]]))
    check = (tt > -0.5) & (tt < dmin + 0.5 * (dmax - dmin))
    inner, ring = int((check & (ll < rad)).sum()), int((check & (ll >= rad) & (ll < cfg.image.ring * rad)).sum())
    if inner < 3 or ring > cfg.image.max_ring * inner:
        return None
    # The viewing plane through the image finger line; a's component across it is dropped.
    return _into_view_plane(a, tip, d, k, cfg.image.gate_deg)


def _untilt(d: np.ndarray, points: np.ndarray, cfg: DirectionConfig) -> np.ndarray:
    """``d`` turned towards the camera by plus.tilt_bias_deg + plus.tilt_bias_z2 * z^2 degrees (z: the hand's median
    depth, m), in the plane through ``d`` and the line of sight to the hand's centroid (the image
    direction is kept). The depth sees the front surface of a tapering finger and hand, and at range
    the thin parts' edge pixels read far: lines fitted to them tilt away from the camera (dev sets:
    ~1.5 deg close and mid, ~3-4 deg far)."""
    delta = math.radians(cfg.plus.tilt_bias_deg + cfg.plus.tilt_bias_z2 * float(np.median(points[:, 2])) ** 2)
    if delta == 0.0:
        return d
    c = points.mean(axis=0)
    v = c / np.linalg.norm(c)
    d = d / np.linalg.norm(d)
    w = d - float(d @ v) * v
    nw = float(np.linalg.norm(w))
    if nw <= 1e-6:
        return d  # along the line of sight: no image direction to keep
    th = max(math.asin(float(np.clip(d @ v, -1.0, 1.0))) - delta, -0.5 * math.pi)
    return math.cos(th) * (w / nw) + math.sin(th) * v


def _skin_sign(d: np.ndarray, part: np.ndarray, skin: np.ndarray | None, seg: HandSegment, cfg: DirectionConfig) -> np.ndarray:
    """``d`` or ``-d``: flipped when, in the image, it points from the fingertip (the pointing part's
    outermost point along ``d``) back into the hand's skin (``skin``: :func:`_skin_pixels`; their centroid
    more than ``plus.skin_sign_min`` m behind the tip, at a cosine below ``plus.skin_sign_cos``): with a weak arm the
    end is a guess, and a hand whose depth holds only the finger (projector shadow, dark skin) still shows
    its fist in colour."""
    k = seg.intrinsics
    if skin is None or k is None:
        return d
    tip = part[int(np.argmax(part @ d))]
    ahead = tip + 0.05 * d
    if tip[2] <= 1e-3 or ahead[2] <= 1e-3:
        return d
    t2, a2 = k.project(np.stack([tip, ahead]))
    e2 = a2 - t2
    g = t2 - skin.mean(axis=0)
    ppm = k.fx / float(tip[2])
    ne, ng = float(np.linalg.norm(e2)), float(np.linalg.norm(g))
    if ng < cfg.plus.skin_sign_min * ppm or ne < cfg.image.foreshortening * 0.05 * ppm:
        return d
    return -d if float(e2 @ g) / (ne * ng) < cfg.plus.skin_sign_cos else d


def _into_view_plane(a: np.ndarray, p2: np.ndarray, d2: np.ndarray, k, gate_deg: float) -> np.ndarray | None:
    """``a`` with its component across the plane through the camera centre and the image line (pixel
    ``p2``, image direction ``d2``) dropped; None when that turns it by more than ``gate_deg``."""
    p = np.array([(p2[0] - k.cx) / k.fx, (p2[1] - k.cy) / k.fy, 1.0])
    normal = np.cross(p, p + np.array([d2[0] / k.fx, d2[1] / k.fy, 0.0]))
    nn = float(np.linalg.norm(normal))
    if nn <= 1e-12:
        return None
    normal /= nn
    out = a - float(a @ normal) * normal
    no = float(np.linalg.norm(out))
    if no <= 1e-6:
        return None
    out /= no
    if math.degrees(math.acos(float(np.clip(out @ a, -1.0, 1.0)))) > gate_deg:
        return None
    return out


def _hand_line(seg: HandSegment, a: np.ndarray, skin: np.ndarray, cfg: DirectionConfig) -> np.ndarray | None:
    """``a`` turned into the plane of the image line from the skin's centroid to its tip (the mean of
    the outermost ``plus.hand_line_share`` of the skin pixels along ``a``'s image direction): a finger
    pointing largely along the line of sight is too short in the image for the thin-finger test, but
    still pulls the hand's tip its way."""
    k = seg.intrinsics
    if k is None or len(skin) < 10:
        return None
    g = np.array([a[0] * k.fx, a[1] * k.fy])  # image direction of a (at the image centre; fine for a sign)
    if float(np.linalg.norm(g)) <= 1e-9:
        return None
    sp = skin @ g
    n = max(3, int(math.ceil(cfg.plus.hand_line_share * len(skin))))
    tip = skin[np.argpartition(sp, len(sp) - n)[-n:]].mean(axis=0)
    d2 = tip - skin.mean(axis=0)
    if float(np.linalg.norm(d2)) < 2.0:
        return None
    return _into_view_plane(a, tip, d2, k, cfg.plus.hand_line_gate_deg)


def _finger_plus(
    points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, arm: np.ndarray, seg: HandSegment
) -> tuple[np.ndarray, np.ndarray] | None:
    skin = _skin_pixels(seg, points, cfg)  # once: the colour steps below all look at the same skin
    out = _finger_plus_raw(points, human, cfg, arm, seg, skin)
    if out is None or cfg.plus.skin_sign_min <= 0 or len(arm) >= cfg.finger.other_end_arm:
        return out
    return _skin_sign(out[0] / np.linalg.norm(out[0]), out[1], skin, seg, cfg), out[1]


def _finger_plus_raw(
    points: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, arm: np.ndarray, seg: HandSegment, skin: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray] | None:
    rough = _arm_axis(points, human, cfg, arm)
    if rough is None:
        return None
    out = _finger(points, human, replace(cfg, finger=replace(cfg.finger, gate_deg=cfg.plus.gate_deg)), arm, pca_ends=True)
    if out is None:
        return None
    if not np.array_equal(out[0], rough[0]):
        # The depth finger was found. Far away its depth is noisy (Kinect: error ~ z^2) while the arm
        # axis's error (wrist deviation) is not: their mean, weighted by depth, beats either.
        a = rough[0] / np.linalg.norm(rough[0])
        f = out[0] / np.linalg.norm(out[0])
        zh = float(np.median(points[:, 2]))
        if cfg.plus.blend_depth > 0 and len(arm) >= cfg.finger.other_end_arm and float(f @ a) > 0:
            wf = 1.0 / (1.0 + (zh / cfg.plus.blend_depth) ** cfg.plus.blend_power)
            f = wf * f + (1.0 - wf) * a
            f = f / np.linalg.norm(f)
        if cfg.image.refine_gate_deg > 0 and skin is not None:
            # The colour image's finger line, where it shows a thin one, refines the depth finger's image direction.
            refine = replace(cfg, image=replace(cfg.image, gate_deg=cfg.image.refine_gate_deg))
            fixed = _finger_image(seg, points, f, refine, skin)
            if fixed is not None:
                f = fixed
        return f, out[1]
    a = rough[0] / np.linalg.norm(rough[0])
    if skin is None:
        return rough
    fixed = _finger_image(seg, points, a, cfg, skin)
    zh = float(np.median(points[:, 2]))
    if fixed is None and cfg.plus.hand_line_depth > 0:
        line = _hand_line(seg, a, skin, cfg)
        if line is not None:
            wl = 1.0 / (1.0 + (zh / cfg.plus.hand_line_depth) ** cfg.plus.hand_line_power)
            fixed = (1 - wl) * a + wl * line
            fixed /= np.linalg.norm(fixed)
    return rough if fixed is None else (fixed, rough[1])


_IMPL = {"thesis": _thesis, "pca": _pca, "tip-line": _tip_line}


def _finger_plus_untilted(
    pts: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, segment: HandSegment
) -> tuple[np.ndarray, np.ndarray] | None:
    """ "finger+": the finger (with the colour steps when the segment's points are all finite), then untilted."""
    arm = _segment_arm(segment)
    out = _finger_plus(pts, human, cfg, arm, segment) if len(pts) == len(segment.points) else _finger(pts, human, cfg, arm, pca_ends=True)
    return None if out is None else (_untilt(out[0], pts, cfg), out[1])


def _geometry(pts: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, segment: HandSegment) -> np.ndarray | None:
    """The "finger+" direction, a unit vector (the geometry that "fused" weighs against the net)."""
    out = _finger_plus_untilted(pts, human, cfg, segment)
    return None if out is None else out[0] / np.linalg.norm(out[0])


class _Images(NamedTuple):
    """The frame's colour, depth, intrinsics and hand box that a segment carries (the image methods' input)."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    box: tuple[int, int, int, int]


def _images(segment: HandSegment) -> _Images | None:
    """The segment's :class:`_Images`, or None when it lacks any of them."""
    rgb, depth, k, box = segment.rgb, segment.depth, segment.intrinsics, segment.box
    if rgb is None or depth is None or k is None or box is None:
        return None
    return _Images(rgb, depth, k, box)


def _landmarks(
    pts: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, segment: HandSegment
) -> tuple[np.ndarray, np.ndarray] | str:
    """ "landmarks": MediaPipe Hands' index finger, MCP -> tip, lifted with depth (pointcog.realism)."""
    from pointcog import realism

    images = _images(segment)
    if images is None:
        return "the landmark direction needs the frame's colour and depth images (HandSegment.rgb, depth, box)"
    d, why = realism.landmark_direction(realism.shared_landmarker(), images.rgb, images.depth, images.intrinsics, images.box)
    return why if d is None else (d, pts)


def _learned(pts: np.ndarray, human: np.ndarray | None, cfg: DirectionConfig, segment: HandSegment) -> tuple[np.ndarray, np.ndarray] | str:
    """ "learned" / "fused" (pointcog.direction_net): the net on the views of the hand box, fused with the
    geometry for "fused"; a reason string when the segment carries no images to look at."""
    from pointcog import direction_net

    images = _images(segment)
    if images is None:
        return "the learned direction needs the frame's colour and depth images (HandSegment.rgb, depth, box)"
    net = direction_net.shared(cfg.learned.models)
    z_hand = float(np.median(pts[:, 2]))
    d, kappa = net.predict(images.rgb, images.depth, images.intrinsics, images.box, z_hand)
    if cfg.method == "fused":
        geo = _geometry(pts, human, cfg, segment)
        gate = cfg.fused.gate_deg if cfg.fused.gate_deg is not None else float(net.calibration.get("gate_deg", 30.0))
        d = direction_net.fuse(d, kappa, geo, net.geometry_kappa(z_hand), gate)
    return d, pts


def run(segment: HandSegment, human_center: np.ndarray | None, config: DirectionConfig = DirectionConfig()) -> PointingDirection:
    """Pointing ray of a hand segment; found=False with a reason for a missing, tiny or degenerate segment."""
    with Stopwatch() as sw:
        res = _run(segment, human_center, config)
    return replace(res, ms=sw.ms)


def _fail(reason: str, method: str) -> PointingDirection:
    return PointingDirection(found=False, reason=reason, method=method)


def _run(segment: HandSegment, human: np.ndarray | None, cfg: DirectionConfig) -> PointingDirection:
    m = cfg.method
    if segment is None or not segment.found:
        return _fail("no hand segment" + (f" ({segment.reason})" if segment is not None and segment.reason else ""), m)
    pts: np.ndarray = np.asarray(segment.points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < max(cfg.min_points, 3):
        return _fail(f"hand segment has {len(pts)} points, fewer than {max(cfg.min_points, 3)}", m)
    if human is not None:
        human = np.asarray(human, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(human)):
            human = None
    _, vals, _ = _axes(pts)
    if not np.isfinite(vals).all() or vals[0] <= 1e-10:
        return _fail("hand segment points are (nearly) all the same point", m)
    if vals[1] <= 1e-9 * vals[0]:
        return _fail("hand segment points are collinear: no hand geometry to read", m)
    out: tuple[np.ndarray, np.ndarray] | None
    if m in LEARNED or m == "landmarks":
        answer = (_learned if m in LEARNED else _landmarks)(pts, human, cfg, segment)
        if isinstance(answer, str):
            return _fail(answer, m)
        out = answer
    elif m == "finger+":
        out = _finger_plus_untilted(pts, human, cfg, segment)
    elif m in ("arm-axis", "finger"):
        out = (_arm_axis if m == "arm-axis" else _finger)(pts, human, cfg, _segment_arm(segment))
    else:
        out = _thesis(pts, human, cfg, _segment_arm(segment)) if m == "thesis" else _IMPL[m](pts, human, cfg)
    if out is None:
        return _fail("no principal direction in the pointing part", m)
    d, part = out
    d = d / np.linalg.norm(d)
    origin = part[int(np.argmax(part @ d))]
    s = (pts - origin) @ d
    p1 = origin + float(s.max()) * d
    p2 = origin + float(s.min()) * d
    return PointingDirection(found=True, ray=Ray(origin, d), pointing_points=part, p1=p1, p2=p2, method=m)
