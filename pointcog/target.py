"""Pointed target object selection (thesis section 3.3, Algorithm 1) and two baselines.

Thesis method ("thesis"): the search volume is the cone around the pointing ray (apex at
the ray origin, axis the ray direction) with half-angle alpha1 = 15 deg; an object is in it
when at least one of its points is. If no object is, the cone is widened to alpha2 = 30 deg.
For each object i, with p1 the outermost hand point along the pointing direction (the
fingertip end) and p2 the other end of the hand:

- theta1(i): angle between the pointing direction and the line from p1 to the object,
- theta2(i): likewise from p2,
- d(i): the smallest distance of the object's points to the hand (the segment p2-p1),

and the object with the lowest score wins, in the alpha1 set

    s1(i) = d(i) sin^3(theta1(i)) sin^2(theta2(i) - theta1(i))          (Eq. 3.1)

else in the alpha2 set

    s2(i) = d(i) sin^3|theta1(i) - theta2(i)|                           (Eq. 3.2)

"The line to the object" is the line to the object's centroid (the mean of its visible
points). With the nearest point instead every object that the ray crosses would score 0
and tie; the centroid keeps the score continuous and is what the angle baseline of the
literature [41] uses. The cone test itself uses every point (the thesis's "at least one
point"). Without p1 / p2, p1 = the ray origin and p2 = p1 - 0.05 m x direction (a 5 cm hand
behind the fingertip, along the ray).

Ours ("ray-likelihood"): the estimated ray is uncertain, and its lateral error grows with
the distance along it (``beta_deg``, 2 deg, is the default direction's angular error, ``sigma0`` the few
centimetres to which the hand's position is known). Each object point at distance s along the ray and d from it has the
Gaussian log-likelihood -(d / sigma(s))^2 / 2 - log sigma(s), sigma(s) = sigma0 + s tan(beta);
an object scores its best point, and the most likely object wins; when that object's nearest point is
more than ``max_lateral_m`` (1 m) off the ray, nothing is chosen: a choice that far off is a wall fragment
or the object in front of a hidden target, and the robot should say "no target" rather than guess. Unlike a cone, nothing is
cut off; unlike the orthogonal distance, an object far along the ray needs to be closer to it,
and the normalisation makes the first object on the ray win over one behind it.

Baselines: "angle" picks the smallest angle between the ray and the line from the ray
origin to the centroid [41]; "distance" the smallest orthogonal distance from the centroid to
the ray [51]. Both only consider objects whose centroid is within baseline_max_deg of the
ray (90 deg: in front of the hand).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from pointcog.stage import StageResult, Stopwatch
from pointcog.types import Intrinsics, Ray

METHODS = ("thesis", "angle", "distance", "ray-likelihood")


class HasPoints(Protocol):
    """Anything with an (N,3) cloud of camera-frame points (an ``ObjectCandidate``); read-only, so frozen
    dataclasses match."""

    @property
    def points(self) -> np.ndarray: ...


@dataclass(frozen=True)
class TargetConfig:
    """method: one of METHODS. alpha1_deg / alpha2_deg: cone half-angles (the thesis's apex
    angles, compared with theta1 as in Algorithm 1). hand_length: p1 - p2 distance when they are
    not given (m). baseline_max_deg: the baselines ignore objects whose centroid is further off
    the ray than this."""

    method: str = "thesis"
    alpha1_deg: float = 15.0
    alpha2_deg: float = 30.0
    hand_length: float = 0.05
    baseline_max_deg: float = 90.0
    sigma0: float = 0.05  # ray-likelihood: lateral uncertainty at the hand (m)
    beta_deg: float = 2.0  # ray-likelihood: angular uncertainty of the direction (the "fused" direction's)
    #: ray-likelihood: no answer when the best object's nearest point is further than this from the ray (m;
    #: None: always answer). The robot then says it cannot tell what was pointed at instead of guessing.
    max_lateral_m: float | None = 1.0
    #: ray-likelihood, given the frame's floor (:class:`FloorView`): no answer when the spot where
    #: the ray meets the floor is in view and the likeliest object is more than this off the ray (m): the ray
    #: passes it by to floor the camera sees, so what was pointed at is not among the objects seen (hidden
    #: behind one, or out of the data). None: no check.
    spot_lateral_m: float | None = 0.35
    #: ray-likelihood, given the floor: no answer when the ray's floor spot is in the image but something nearer
    #: stands in front of it, the likeliest object lies wholly before that spot (its farthest point
    #: :data:`SPOT_BEYOND_M` nearer) and more than this off the ray (m): the ray passes over it to a spot hidden
    #: behind it. None: no check.
    hidden_lateral_m: float | None = 0.15

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"TargetConfig.method must be one of {METHODS}, got {self.method!r}")
        if not (0 < self.alpha1_deg <= self.alpha2_deg < 90):
            raise ValueError("TargetConfig needs 0 < alpha1_deg <= alpha2_deg < 90")
        if not (self.sigma0 > 0 and 0 <= self.beta_deg < 90):
            raise ValueError("TargetConfig needs sigma0 > 0 and 0 <= beta_deg < 90")
        if self.max_lateral_m is not None and not self.max_lateral_m > 0:
            raise ValueError(f"TargetConfig.max_lateral_m must be > 0 or None, got {self.max_lateral_m!r}")
        if self.spot_lateral_m is not None and not self.spot_lateral_m > 0:
            raise ValueError(f"TargetConfig.spot_lateral_m must be > 0 or None, got {self.spot_lateral_m!r}")
        if self.hidden_lateral_m is not None and not self.hidden_lateral_m > 0:
            raise ValueError(f"TargetConfig.hidden_lateral_m must be > 0 or None, got {self.hidden_lateral_m!r}")


@dataclass(frozen=True, kw_only=True)
class TargetSelection(StageResult):
    """The selected candidate (index into the candidates passed in) and per-candidate figures.

    scores: the score each candidate was ranked by (s1, s2, angle in radians, or distance in
    metres, per method and cone), inf for candidates that were not ranked. cone: "alpha1" or
    "alpha2" for the thesis method, None otherwise. min_angle_deg: angle of each candidate's
    closest-to-the-axis point from the ray; theta1_deg / theta2_deg / distance: the Eq. 3.1
    terms per candidate (nan for empty candidates).
    """

    index: int | None = None
    scores: tuple[float, ...] = ()
    cone: str | None = None
    method: str = "thesis"
    min_angle_deg: tuple[float, ...] = ()
    theta1_deg: tuple[float, ...] = ()
    theta2_deg: tuple[float, ...] = ()
    distance: tuple[float, ...] = ()


@dataclass(frozen=True)
class FloorView:
    """What the target stage may see of the frame besides the candidates, to tell where the ray lands: the floor
    plane (a, b, c, d; camera frame, unit normal up, None when none was found), the depth image (m) and its
    intrinsics."""

    plane: np.ndarray | None
    depth: np.ndarray
    intrinsics: Intrinsics


#: The camera reads a floor spot as hidden when the depth it sees there is this much nearer than the spot (m).
SPOT_HIDDEN_M = 0.2
#: An object lies wholly before a floor spot when its farthest point is this much nearer than the spot (m).
SPOT_BEYOND_M = 0.15


@dataclass(frozen=True)
class Landing:
    """Where the ray meets the floor in the image (camera frame) and the depth the camera reads there (m)."""

    spot: np.ndarray
    seen_depth: float

    @property
    def hidden(self) -> bool:
        """Something nearer than the spot stands in front of it."""
        return self.seen_depth < float(self.spot[2]) - SPOT_HIDDEN_M


def run(
    ray: Ray,
    candidates: Sequence[HasPoints],
    p1: np.ndarray | None = None,
    p2: np.ndarray | None = None,
    config: TargetConfig = TargetConfig(),
    floor: FloorView | None = None,
) -> TargetSelection:
    """Select the pointed candidate with ``config.method``; found=False (with a reason) when
    there are no candidates or none qualifies (both cones empty, everything behind the hand, or, for
    ray-likelihood, the likeliest too far off the ray: ``max_lateral_m``, or ``spot_lateral_m`` when ``floor``
    shows where the ray lands, or ``hidden_lateral_m`` when that spot is hidden behind the likeliest)."""
    with Stopwatch() as sw:
        checks_spot = config.method == "ray-likelihood" and (config.spot_lateral_m is not None or config.hidden_lateral_m is not None)
        land = landing(ray, floor) if floor is not None and checks_spot else None
        result = _run(ray, candidates, p1, p2, config, land)
    return replace(result, ms=sw.ms)


def _point(p: np.ndarray | None) -> np.ndarray | None:
    if p is None:
        return None
    a = np.asarray(p, dtype=np.float64).reshape(-1)
    return a[:3] if a.size >= 3 and np.all(np.isfinite(a[:3])) else None


def _angle(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Angle (radians) between unit vector v and each row of w; pi/2 for zero rows."""
    n = np.linalg.norm(w, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(n > 0, (w @ v) / n, 0.0)
    return np.arccos(np.clip(c, -1.0, 1.0))


def _run(ray: Ray, candidates: Sequence[HasPoints], p1_in, p2_in, cfg: TargetConfig, land: Landing | None = None) -> TargetSelection:
    method = cfg.method
    k = len(candidates)
    if k == 0:
        return TargetSelection(found=False, reason="no candidate objects", method=method)
    v = ray.direction
    o = ray.origin
    p1 = _point(p1_in)
    p1 = o if p1 is None else p1
    p2 = _point(p2_in)
    p2 = p1 - cfg.hand_length * v if p2 is None or np.allclose(p2, p1) else p2

    # Stack every candidate's finite points once; objects are runs of consecutive rows.
    pts_list = [np.asarray(getattr(c, "points", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3) for c in candidates]
    sizes = np.array([len(p) for p in pts_list], dtype=np.int64)
    P = np.concatenate(pts_list) if sizes.sum() else np.zeros((0, 3))
    finite = np.isfinite(P).all(axis=1)
    if not finite.all():  # drop non-finite rows, keeping each candidate's run
        sizes = np.bincount(np.repeat(np.arange(k), sizes)[finite], minlength=k).astype(np.int64)
        P = P[finite]
    nonempty = sizes > 0
    if not nonempty.any():
        return TargetSelection(found=False, reason="candidates have no finite points", method=method)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])[nonempty]
    idx = np.flatnonzero(nonempty)

    # Per point, from one (N,3) x (3,3) product: distance along the ray, lateral distance (and so
    # the angle from the axis) and the distance to the hand segment p2-p1.
    q = P - o
    ab = p1 - p2
    b0 = o - p2
    proj = q @ np.stack([v, ab, b0], axis=1)
    qq = np.einsum("ij,ij->i", q, q)
    along = proj[:, 0]
    lateral = np.sqrt(np.maximum(qq - along * along, 0.0))
    L2 = float(ab @ ab)
    w_ab = proj[:, 1] + float(b0 @ ab)  # (P - p2) . ab
    seg_s = np.zeros(len(P)) if L2 == 0 else np.clip(w_ab / L2, 0.0, 1.0)
    ww = qq + 2.0 * proj[:, 2] + float(b0 @ b0)  # |P - p2|^2
    seg_d = np.sqrt(np.maximum(ww - 2.0 * seg_s * w_ab + seg_s * seg_s * L2, 0.0))

    nan = np.full(k, np.nan)
    centroid = np.full((k, 3), np.nan)
    centroid[idx] = np.add.reduceat(P, starts, axis=0) / sizes[idx, None]
    min_ang, theta1, theta2, dist = nan.copy(), nan.copy(), nan.copy(), nan.copy()
    # Cone test over every point: the smallest angle of an object's points from the axis.
    min_ang[idx] = np.minimum.reduceat(np.arctan2(lateral, along), starts)
    theta1[idx] = _angle(v, centroid[idx] - p1)
    theta2[idx] = _angle(v, centroid[idx] - p2)
    dist[idx] = np.minimum.reduceat(seg_d, starts)
    # The per-candidate figures every answer carries; each return below is this with its outcome.
    figures = TargetSelection(
        found=False,
        method=method,
        min_angle_deg=tuple(np.degrees(min_ang).tolist()),
        theta1_deg=tuple(np.degrees(theta1).tolist()),
        theta2_deg=tuple(np.degrees(theta2).tolist()),
        distance=tuple(dist.tolist()),
    )
    scores = np.full(k, np.inf)
    cone: str | None = None
    if method == "thesis":
        a1, a2 = math.radians(cfg.alpha1_deg), math.radians(cfg.alpha2_deg)
        in1 = nonempty & (min_ang <= a1)
        in2 = nonempty & (min_ang <= a2)
        if in1.any():
            cone, sel = "alpha1", in1
            scores[sel] = dist[sel] * np.sin(theta1[sel]) ** 3 * np.sin(theta2[sel] - theta1[sel]) ** 2  # Eq. 3.1
        elif in2.any():
            cone, sel = "alpha2", in2
            scores[sel] = dist[sel] * np.sin(np.abs(theta1[sel] - theta2[sel])) ** 3  # Eq. 3.2
        else:
            return replace(
                figures,
                scores=tuple(scores.tolist()),
                reason=f"no object within {cfg.alpha2_deg:g} deg of the pointing ray (closest {np.nanmin(np.degrees(min_ang)):.1f} deg)",
            )
    elif method == "ray-likelihood":
        sigma = cfg.sigma0 + np.maximum(along, 0.0) * math.tan(math.radians(cfg.beta_deg))
        nll = 0.5 * (lateral / sigma) ** 2 + np.log(sigma)
        nll[along <= 0] = np.inf  # behind the hand
        scores[idx] = np.minimum.reduceat(nll, starts)
        if not np.isfinite(scores).any():
            return replace(figures, scores=tuple(scores.tolist()), reason="every object is behind the hand")
        if cfg.max_lateral_m is not None or land is not None:
            best_point = np.minimum.reduceat(np.where(along > 0, lateral, np.inf), starts)
            likeliest = int(np.argmin(scores[idx]))
            near = float(best_point[likeliest])
            if cfg.max_lateral_m is not None and near > cfg.max_lateral_m:
                return replace(
                    figures,
                    scores=tuple(scores.tolist()),
                    reason=f"no object near the pointing ray: the likeliest is {near:.2f} m off it (more than {cfg.max_lateral_m:g} m)",
                )
            # The robot sees where the ray lands, and the ray passes its likeliest object by: what was pointed at
            # is not among the objects seen (a ball hidden behind the trash can that would otherwise be chosen).
            if land is not None:
                far = float(np.maximum.reduceat(P[:, 2], starts)[likeliest])
                problem = _spot_problem(cfg, land, near, far, float(np.linalg.norm(land.spot - o)))
                if problem:
                    return replace(figures, scores=tuple(scores.tolist()), reason=problem)
    else:
        ang0 = np.full(k, np.nan)
        ang0[idx] = _angle(v, centroid[idx] - o)
        sel = nonempty & (ang0 < math.radians(cfg.baseline_max_deg))
        if not sel.any():
            return replace(
                figures,
                scores=tuple(scores.tolist()),
                reason=f"no object centroid within {cfg.baseline_max_deg:g} deg of the ray (all behind the hand)",
            )
        if method == "angle":
            scores[sel] = ang0[sel]
        else:
            w = centroid[sel] - o
            scores[sel] = np.linalg.norm(w - np.outer(w @ v, v), axis=1)
    best = int(np.argmin(scores))
    return replace(figures, found=True, index=best, scores=tuple(scores.tolist()), cone=cone)


# --------------------------------------------------------------------------- the pointed spot hidden


def floor_spot(ray: Ray, floor_plane: np.ndarray | None, max_range_m: float = 12.0) -> np.ndarray | None:
    """Where ``ray`` meets the floor plane (a, b, c, d; camera frame, unit normal up), or None when it points
    level or up, or meets it further than ``max_range_m``."""
    if floor_plane is None:
        return None
    plane = np.asarray(floor_plane, dtype=np.float64).reshape(-1)
    if plane.size != 4 or not np.all(np.isfinite(plane)):
        return None
    n, d = plane[:3], float(plane[3])
    down = float(n @ ray.direction)
    if down >= -1e-6:
        return None
    s = -(float(n @ ray.origin) + d) / down
    return ray.origin + s * ray.direction if 0.0 < s <= max_range_m else None


def _seen_depth(depth: np.ndarray, intrinsics: Intrinsics, point: np.ndarray, half: int = 2) -> float | None:
    """The median valid depth (m) of the (2 half + 1)^2 pixels around ``point``'s image, None out of view."""
    if point[2] <= 0.1:
        return None
    k = intrinsics
    u = int(round(k.fx * point[0] / point[2] + k.cx))
    v = int(round(k.fy * point[1] / point[2] + k.cy))
    h, w = depth.shape[:2]
    if not (half <= u < w - half and half <= v < h - half):
        return None
    z = np.asarray(depth[v - half : v + half + 1, u - half : u + half + 1], dtype=np.float64)
    z = z[np.isfinite(z) & (z > 0)]
    return float(np.median(z)) if z.size else None


def landing(ray: Ray, floor: FloorView) -> Landing | None:
    """Where ``ray`` meets the floor when that spot is in the image with a depth reading, and the depth read
    there; None out of view: nothing can be said of what lies there."""
    spot = floor_spot(ray, floor.plane)
    seen = None if spot is None else _seen_depth(floor.depth, floor.intrinsics, spot)
    return None if spot is None or seen is None else Landing(spot, seen)


def landing_spot(ray: Ray, floor: FloorView) -> np.ndarray | None:
    """The spot of :func:`landing` (None out of view)."""
    got = landing(ray, floor)
    return None if got is None else got.spot


def _spot_problem(cfg: TargetConfig, land: Landing, near: float, far: float, spot_m: float) -> str:
    """Why the likeliest object (``near`` m off the ray at its nearest point, ``far`` m deep at its farthest) is
    not what was pointed at, given where the ray lands ``spot_m`` m from the hand; "" when nothing says so.
    Seen floor: the ray passes the object by to it (a ball hidden behind the trash can that would otherwise be
    chosen). A hidden spot: the ray passes over the object to floor behind it."""
    if cfg.spot_lateral_m is not None and near > cfg.spot_lateral_m:
        return (
            f"the ray meets the floor in view {spot_m:.2f} m from the hand, and the likeliest object is "
            f"{near:.2f} m off it (more than {cfg.spot_lateral_m:g} m): what was pointed at is not among the "
            "objects seen (it may be hidden behind one)"
        )
    depth = float(land.spot[2])
    if land.hidden and cfg.hidden_lateral_m is not None and near > cfg.hidden_lateral_m and far < depth - SPOT_BEYOND_M:
        return (
            f"the ray passes {near:.2f} m over the likeliest object (more than {cfg.hidden_lateral_m:g} m) and "
            f"meets the floor {depth:.2f} m deep, behind it (its far side {far:.2f} m deep), where the camera "
            f"sees {land.seen_depth:.2f} m: what was pointed at may be hidden behind it"
        )
    return ""
