"""Floor removal and candidate floor objects (thesis section 3.3, first paragraph).

The thesis removes the ground plane and runs the section 2.3.3 segmentation on the
rest: every remaining segment is a candidate object ("objects are located on the
ground and separately from each other"). Here:

1. Floor plane, in the camera optical frame as ``(a, b, c, d)`` with ``a x + b y + c z + d = 0``,
   unit normal pointing up (towards the camera, so ``d`` is the camera height):
   ``"ransac"`` fits planes with Open3D's RANSAC on a strided subsample of the lower image
   half (a few thousand points) and keeps the first one that is roughly horizontal for a
   camera with roll ~0 and a pitch in ``pitch_range_deg`` and that lies below the camera;
   ``"odometry"`` maps the world plane z = 0 through ``frame.T_world_camera`` and checks it
   against the data (refined by least squares on its inliers; RANSAC when it disagrees).
2. Points are removed when they are floor (height <= floor_margin, or below the plane),
   outside [min_range, max_range], or higher than ``max_height`` (ceiling, wall tops).
3. The remaining pixels are segmented with :func:`pointcog.segment.segment_grid`.
4. Segments are dropped when they are structure, not objects: wider than
   ``max_extent`` along the floor (walls) or reaching within ``ceiling_margin`` of the
   ``max_height`` cut (a wall or door cut by the height limit, something hung from the ceiling);
   when they are the person or the hand (see :func:`_excluded`); or when they have
   fewer than ``min_points`` points.

:func:`object_cloud` gives the chosen candidate's points in the world frame, with the pieces the
segmentation cut it into: what the robot learns or recognises (the closed loop, the env policy, bags).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import scipy.ndimage

from pointcog.segment import SegmentConfig, box_pixels, segment_grid
from pointcog.stage import StageResult, Stopwatch
from pointcog.types import Intrinsics, RGBDFrame

Box = tuple[float, float, float, float]
FLOOR_METHODS = ("ransac", "odometry")


@dataclass(frozen=True)
class ObjectsConfig:
    """Floor removal and object segmentation settings (metres, degrees).

    floor_method (default "odometry": the camera height and tilt from the pose, no RANSAC when the
    data agrees): "odometry" uses the pose's plane when the data supports it, else RANSAC;
    "ransac" fits the data. Both fall back to the pose's plane, unchecked but not contradicted,
    when the data holds no plausible plane (floor out of view). ransac_distance / _iterations /
    _max_planes: the Open3D fit (planes that are not floor-like are removed and the fit
    repeated). downsample: pixel stride of the RANSAC subsample of the lower image half.
    pitch_range_deg / up_tolerance_deg: the floor normal must be within up_tolerance_deg of the
    "up" of a camera with roll 0 and a pitch in pitch_range_deg (positive = tilted down, as in
    scene files). camera_height_range: how far below the camera the plane may lie.
    floor_margin: points up to this height above the plane are floor. min_range / max_range:
    depth readings used (min_range also drops the robot's own body). max_height: points higher
    above the floor are ceiling / wall tops; ceiling_margin: a segment whose top comes within
    this of max_height is structure. max_extent: a segment wider than this along the floor is a
    wall; so is one whose height span x extent reaches wall_min_area (m^2) and that is flat (RMS
    off its plane below wall_flatness) and vertical (normal within wall_tilt_deg of horizontal),
    a wall piece cut out by an occluder. min_points: smallest candidate. floor_touch /
    exclude_fraction / exclude_height_ratio / reach: see :func:`_excluded`. odometry_agree_deg /
    odometry_agree_m / odometry_min_inliers / odometry_below: see :func:`_odometry_floor`.
    segment: the Eq. 2.2/2.3 segmentation settings (thesis Table 2.2 defaults).
    """

    floor_method: str = "odometry"
    ransac_distance: float = 0.02
    ransac_iterations: int = 200
    ransac_max_planes: int = 3
    downsample: int = 6
    pitch_range_deg: tuple[float, float] = (-30.0, 30.0)
    up_tolerance_deg: float = 15.0
    camera_height_range: tuple[float, float] = (0.1, 2.5)
    floor_margin: float = 0.015
    min_range: float = 0.4
    max_range: float = 4.5
    max_height: float = 2.2
    max_extent: float = 2.5
    wall_min_area: float = 1.0
    wall_flatness: float = 0.02
    wall_tilt_deg: float = 15.0
    ceiling_margin: float = 0.1
    min_points: int = 30
    floor_touch: float = 0.12
    exclude_fraction: float = 0.5
    exclude_height_ratio: float = 0.6
    reach: float = 0.9
    odometry_agree_deg: float = 5.0
    odometry_agree_m: float = 0.05
    odometry_min_inliers: float = 0.2
    odometry_below: float = 0.02
    segment: SegmentConfig = field(default_factory=SegmentConfig)

    def __post_init__(self) -> None:
        if self.floor_method not in FLOOR_METHODS:
            raise ValueError(f"ObjectsConfig.floor_method must be one of {FLOOR_METHODS}, got {self.floor_method!r}")
        if self.downsample < 1:
            raise ValueError("ObjectsConfig.downsample must be >= 1")
        if not (self.ransac_distance > 0 and self.max_range > self.min_range >= 0):
            raise ValueError("ObjectsConfig: ransac_distance must be > 0 and max_range > min_range >= 0")


@dataclass(frozen=True)
class ObjectCandidate:
    """One candidate floor object: a segment left after floor removal.

    points (N,3) and centroid / box_min / box_max (axis-aligned box of the points) are in the
    camera optical frame; pixels (N,2) int (u, v); height_min / height_max: lowest and highest
    point above the floor plane (m); extent: horizontal size along the floor, the diagonal of the points' box in a floor frame (m).
    """

    label: int
    points: np.ndarray
    pixels: np.ndarray
    centroid: np.ndarray
    box_min: np.ndarray
    box_max: np.ndarray
    n_points: int
    height_min: float = 0.0
    height_max: float = 0.0
    extent: float = 0.0


@dataclass(frozen=True, kw_only=True)
class FloorObjects(StageResult):
    """Floor plane (a, b, c, d; camera frame, unit normal up), candidates and the (H,W) labels.

    labels: segment label per pixel (-1 = floor / removed / noise), with the candidates'
    labels; dropped segments are -1. floor_source: "ransac", "odometry" or "" (none found).
    dropped: (label, why) for each segment that was not kept.
    """

    floor_plane: np.ndarray | None = None
    candidates: tuple[ObjectCandidate, ...] = ()
    labels: np.ndarray = field(default_factory=lambda: np.full((0, 0), -1, dtype=np.int32))
    floor_source: str = ""
    dropped: tuple[tuple[int, str], ...] = ()


# --------------------------------------------------------------------------- floor plane


def _up_ok(n: np.ndarray, cfg: ObjectsConfig) -> bool:
    """Is unit normal n (camera frame, oriented up) within up_tolerance_deg of a plausible up?

    For a camera pitched down by p with no roll, world up in the optical frame is
    (0, -cos p, -sin p); n is compared with the nearest such vector for p in pitch_range_deg.
    """
    pitch = -math.degrees(math.atan2(n[2], -n[1]))
    lo, hi = cfg.pitch_range_deg
    p = math.radians(min(max(pitch, lo), hi))
    up = np.array([0.0, -math.cos(p), -math.sin(p)])
    return math.degrees(math.acos(float(np.clip(n @ up, -1.0, 1.0)))) <= cfg.up_tolerance_deg


def _oriented(plane: np.ndarray) -> np.ndarray:
    """Unit-normal plane oriented so that the camera origin is on its positive side (d > 0)."""
    plane = np.asarray(plane, dtype=np.float64)
    plane = plane / np.linalg.norm(plane[:3])
    return -plane if plane[3] < 0 else plane


def _plausible(plane: np.ndarray, cfg: ObjectsConfig) -> bool:
    lo, hi = cfg.camera_height_range
    return bool(np.all(np.isfinite(plane))) and lo <= plane[3] <= hi and _up_ok(plane[:3], cfg)


def _lsq_plane(pts: np.ndarray) -> np.ndarray:
    """Least-squares plane through (N,3) points (smallest principal axis), oriented d > 0."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[2]
    return _oriented(np.append(n, -n @ c))


def _rays(intrinsics: Intrinsics, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates (x/z per column, y/z per row), float32."""
    xn = (np.arange(w, dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx)
    yn = (np.arange(h, dtype=np.float32) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy)
    return xn, yn


def _subsample(depth: np.ndarray, valid: np.ndarray, xn: np.ndarray, yn: np.ndarray, stride: int) -> np.ndarray:
    """Strided subsample of the lower image half's valid points, (N,3) float64."""
    h = depth.shape[0]
    z = depth[h // 2 :: stride, ::stride]
    ok = valid[h // 2 :: stride, ::stride]
    vs, us = np.nonzero(ok)
    zz = z[vs, us]
    return np.stack([xn[::stride][us] * zz, yn[h // 2 :: stride][vs] * zz, zz], axis=1).astype(np.float64)


def _ransac_floor(sample: np.ndarray, cfg: ObjectsConfig) -> np.ndarray | None:
    """First roughly horizontal plane below the camera among up to ransac_max_planes RANSAC fits."""
    if len(sample) < 50:
        return None
    import open3d as o3d  # imported here: only this step needs it

    o3d.utility.random.seed(0)
    rest = sample
    for _ in range(cfg.ransac_max_planes):
        if len(rest) < 50:
            return None
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(rest))
        model, found = pcd.segment_plane(cfg.ransac_distance, 3, cfg.ransac_iterations)
        inliers = np.asarray(found, dtype=np.int64)
        if len(inliers) < 3:
            return None
        plane = _oriented(np.asarray(model))
        if _plausible(plane, cfg):
            refined = _lsq_plane(rest[inliers])
            return refined if _plausible(refined, cfg) else plane
        keep = np.ones(len(rest), dtype=bool)
        keep[inliers] = False
        rest = rest[keep]
    return None


def _odometry_floor(T_world_camera: np.ndarray, sample: np.ndarray, cfg: ObjectsConfig, strict: bool) -> np.ndarray | None:
    """World z = 0 in the camera frame, refined on the data; None if the data disagrees.

    z_world = R[2] . p + t[2], so the plane is (R[2], t[2]). Points within odometry_agree_m of
    it are refitted by least squares; the pose is trusted when at least odometry_min_inliers of
    the subsample (and 50 points) support it and the refit moves it by less than
    odometry_agree_deg / odometry_agree_m. strict=False (no plane found in the data: the floor is
    out of view): with too little support the pose is used as it is unless more than
    odometry_below of the points lie below the plane.
    """
    T = np.asarray(T_world_camera, dtype=np.float64)
    plane = _oriented(np.append(T[2, :3], T[2, 3]))
    if not _plausible(plane, cfg):
        return None
    hgt = sample @ plane[:3] + plane[3]
    near = np.abs(hgt) <= cfg.odometry_agree_m
    if near.sum() < max(50, cfg.odometry_min_inliers * len(sample)):
        if strict:
            return None
        # The floor is (mostly) out of view: trust the pose unless the data contradicts it,
        # i.e. unless more than odometry_below of the points lie well below the plane.
        below = float(np.mean(hgt < -cfg.odometry_agree_m)) if len(sample) else 0.0
        return plane if below <= cfg.odometry_below else None
    refined = _lsq_plane(sample[near])
    angle = math.degrees(math.acos(float(np.clip(refined[:3] @ plane[:3], -1.0, 1.0))))
    if angle > cfg.odometry_agree_deg or abs(refined[3] - plane[3]) > cfg.odometry_agree_m:
        return None
    return refined


def _floor(frame: RGBDFrame, sample: np.ndarray, cfg: ObjectsConfig) -> tuple[np.ndarray | None, str]:
    """(plane, source). "odometry": the pose's plane if the data supports it, else RANSAC;
    "ransac": RANSAC. Either way, when no plane is found in the data (floor out of view), the
    pose's plane as it is, unless the data contradicts it."""
    T = frame.T_world_camera
    if cfg.floor_method == "odometry" and T is not None:
        plane = _odometry_floor(T, sample, cfg, strict=True)
        if plane is not None:
            return plane, "odometry"
    plane = _ransac_floor(sample, cfg)
    if plane is not None:
        return plane, "ransac"
    plane = None if T is None else _odometry_floor(T, sample, cfg, strict=False)
    return (plane, "odometry") if plane is not None else (None, "")


# --------------------------------------------------------------------------- exclusion


def _box_window(box: Box | None, h: int, w: int) -> tuple[int, int, int, int] | None:
    """Inclusive pixel window (x0, y0, x1, y1) of an xyxy box (:func:`pointcog.segment.box_pixels`,
    whose window is half-open); None for no box, a malformed one or one outside the image."""
    win = None if box is None else box_pixels(box, h, w)
    return None if win is None else (win[0], win[1], win[2] - 1, win[3] - 1)


@dataclass(frozen=True)
class _Segments:
    """The kept segments of a frame as arrays (one row per segment) over their pixels sorted by
    segment: segment i owns rows starts[i]:ends[i] of pixels (M,2) (u, v) and points (M,3); the rows
    of dropped segments lie between them."""

    labels: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    pixels: np.ndarray
    points: np.ndarray
    hmin: np.ndarray
    hmax: np.ndarray
    extent: np.ndarray
    centroid: np.ndarray
    ground: np.ndarray  # centroid projected onto the floor plane (camera frame)

    @property
    def sizes(self) -> np.ndarray:
        return self.ends - self.starts


def _excluded(segs: _Segments, boxes: list[tuple[int, int, int, int]], cfg: ObjectsConfig, rows: int) -> set[int]:
    """Indices of the segments that are the person or the hand rather than floor objects.

    Per box (the human box, the hand box): a segment is "in" the box when at least
    exclude_fraction of its pixels lie inside it. It may still be a floor object seen in front
    of or behind the person when it stands on the floor (lowest point within floor_touch, or
    cut by the bottom image edge) and
    its image height is below exclude_height_ratio of the box's. The largest in-box segment
    that is not such an object is the body (or the hand); it goes, and so does every other
    in-box segment that is not such an object and whose floor position lies within ``reach``
    of the body's (arms, the other hand, a leg split off): a lamp standing beside the person
    but well behind them stays.
    """
    out: set[int] = set()
    if len(segs.starts) == 0:
        return out
    u, v = segs.pixels[:, 0], segs.pixels[:, 1]
    st, en = segs.starts, segs.ends
    sizes = segs.sizes
    # The runs need not be contiguous: reduceat over (start, end) pairs, keeping every other result.
    bounds: np.ndarray = np.stack([st, en], axis=1).ravel()
    if bounds[-1] == len(v):
        bounds = bounds[:-1]
    vmin = np.minimum.reduceat(v, bounds)[::2]
    vmax = np.maximum.reduceat(v, bounds)[::2]
    dist = np.linalg.norm(segs.centroid, axis=1)
    for x0, y0, x1, y1 in boxes:
        inside = ((u >= x0) & (u <= x1) & (v >= y0) & (v <= y1)).astype(np.int64)
        frac = np.add.reduceat(inside, bounds)[::2] / sizes
        small = (vmax - vmin + 1) < cfg.exclude_height_ratio * (y1 - y0 + 1)
        member = (frac >= cfg.exclude_fraction) & ~((segs.hmin <= cfg.floor_touch) & small)
        if not member.any():
            continue
        cut = small & (vmax >= rows - 2)
        ids = np.flatnonzero(member)
        body = int(ids[np.argmax(sizes[ids])])  # the first of the largest, as max() over a list
        near = float(dist[body])
        far_off = np.linalg.norm(segs.ground - segs.ground[body], axis=1) > cfg.reach
        # A small segment cut by the bottom image edge well in front of the body is an object
        # whose foot is out of view (a stool before the person), not a leg.
        stool = cut & (dist < near - cfg.reach / 3)
        keep = member & ~far_off & ~stool
        keep[body] = True
        out.update(int(k) for k in np.flatnonzero(keep))
    return out


# --------------------------------------------------------------------------- stage


def run(frame: RGBDFrame, config: ObjectsConfig = ObjectsConfig(), exclude: tuple[Box, ...] = ()) -> FloorObjects:
    """Floor plane and candidate floor objects of one frame (thesis 3.3).

    exclude: pixel boxes (xyxy) of things that are not objects, typically the human box and
    the hand box from detection. Never raises on blank, NaN, inf or tiny frames: the result
    then says found=False with a reason (also when no floor plane or no object is found).
    """
    with Stopwatch() as sw:
        result = _run(frame, config, exclude)
    return FloorObjects(**{**result.__dict__, "ms": sw.ms})


def _run(frame: RGBDFrame, cfg: ObjectsConfig, exclude: tuple[Box, ...]) -> FloorObjects:
    h, w = frame.depth.shape
    empty = np.full((h, w), -1, dtype=np.int32)
    depth = np.asarray(frame.depth, dtype=np.float32)
    valid = (depth >= cfg.min_range) & (depth <= cfg.max_range)  # False for NaN and inf too
    n_valid = int(np.count_nonzero(valid))
    if n_valid < cfg.min_points:
        return FloorObjects(found=False, reason=f"only {n_valid} valid depth pixels in range", labels=empty)
    xn, yn = _rays(frame.intrinsics, h, w)

    sample = _subsample(depth, valid, xn, yn, cfg.downsample)
    plane, source = _floor(frame, sample, cfg)
    if plane is None:
        return FloorObjects(found=False, reason="no floor plane found", labels=empty)

    # Height above the plane, n . (xn z, yn z, z) + d, without the (H,W,3) point image.
    a, b, c = (np.float32(x) for x in plane[:3])
    with np.errstate(invalid="ignore", over="ignore"):  # invalid depth: any height, masked by valid
        height = depth * ((a * xn)[None, :] + (b * yn + c)[:, None]) + np.float32(plane[3])
    remaining = valid & (height > cfg.floor_margin) & (height <= cfg.max_height)
    if int(np.count_nonzero(remaining)) < cfg.min_points:
        return FloorObjects(found=False, reason="nothing above the floor", floor_plane=plane, labels=empty, floor_source=source)
    labels = _segment_regions(depth, frame.rgb, frame.intrinsics, remaining, cfg.segment, cfg.min_points)

    boxes = [b for b in (_box_window(x, h, w) for x in exclude) if b is not None]
    segs, dropped = _measure(labels, depth, xn, yn, height, plane, cfg)
    gone = _excluded(segs, boxes, cfg, h) if boxes else set()
    out = np.full(h * w, -1, dtype=np.int32)
    candidates: list[ObjectCandidate] = []
    for k in range(len(segs.starts)):
        lab = int(segs.labels[k])
        if k in gone:
            dropped.append((lab, "person/hand (excluded box)"))
            continue
        st, en = int(segs.starts[k]), int(segs.ends[k])
        pix = segs.pixels[st:en]
        pts = segs.points[st:en]
        out[pix[:, 1] * w + pix[:, 0]] = lab
        candidates.append(
            ObjectCandidate(
                label=lab,
                points=pts,
                pixels=pix,
                centroid=segs.centroid[k],
                box_min=pts.min(axis=0),
                box_max=pts.max(axis=0),
                n_points=en - st,
                height_min=float(segs.hmin[k]),
                height_max=float(segs.hmax[k]),
                extent=float(segs.extent[k]),
            )
        )
    out = out.reshape(h, w)
    if not candidates:
        return FloorObjects(
            found=False, reason="no object above the floor", floor_plane=plane, labels=out, floor_source=source, dropped=tuple(dropped)
        )
    return FloorObjects(
        found=True, floor_plane=plane, candidates=tuple(candidates), labels=out, floor_source=source, dropped=tuple(dropped)
    )


def _measure(
    labels: np.ndarray, depth: np.ndarray, xn: np.ndarray, yn: np.ndarray, height: np.ndarray, plane: np.ndarray, cfg: ObjectsConfig
) -> tuple[_Segments, list[tuple[int, str]]]:
    """Per-segment sizes, heights, floor extents and centroids in one pass over the labelled pixels
    (sorted by label, then per-segment reductions); drops the small ones, structure and walls."""
    h, w = labels.shape
    flat = labels.ravel()
    idx = np.flatnonzero(flat >= 0)
    dropped: list[tuple[int, str]] = []
    empty = _Segments(
        *(np.zeros(0, np.int64),) * 3, np.zeros((0, 2), np.int32), np.zeros((0, 3)), *(np.zeros(0),) * 3, np.zeros((0, 3)), np.zeros((0, 3))
    )
    if idx.size == 0:
        return empty, dropped
    labs = flat[idx]
    # Labels are small: a 16-bit stable sort is a radix sort.
    key = labs.astype(np.int16) if int(labs.max()) < 32767 else labs
    order = idx[np.argsort(key, kind="stable")]
    labs = flat[order]
    starts = np.flatnonzero(np.r_[True, labs[1:] != labs[:-1]])
    ends = np.r_[starts[1:], labs.size]
    sizes = ends - starts
    vs, us = np.divmod(order, w)
    z = depth.ravel()[order]
    # The same float32 products as Intrinsics.backproject, then float64.
    P = np.stack([xn[us] * z, yn[vs] * z, z], axis=1).astype(np.float64)
    H = height.ravel()[order]
    n = plane[:3]
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n  # camera x along the floor
    e1 /= max(float(np.linalg.norm(e1)), 1e-9)
    e2 = np.cross(n, e1)
    XY = P @ np.stack([e1, e2], axis=1)
    hmin = np.minimum.reduceat(H, starts).astype(np.float64)
    hmax = np.maximum.reduceat(H, starts).astype(np.float64)
    span = np.maximum.reduceat(XY, starts) - np.minimum.reduceat(XY, starts)
    extent = np.hypot(span[:, 0], span[:, 1])
    keep = np.ones(len(starts), dtype=bool)
    for k in range(len(starts)):
        lab = int(labs[starts[k]])
        if sizes[k] < cfg.min_points:
            why = "small"
        elif hmax[k] >= cfg.max_height - cfg.ceiling_margin:
            why = "structure (reaches the height limit)"
        elif extent[k] > cfg.max_extent:
            why = "wall (wide)"
        elif (hmax[k] - hmin[k]) * extent[k] >= cfg.wall_min_area and _vertical_plane(P[starts[k] : ends[k]], n, cfg):
            why = "wall (large vertical plane)"
        else:
            continue
        keep[k] = False
        dropped.append((lab, why))
    if not keep.any():
        return empty, dropped
    # Kept segments stay views into the sorted arrays (no second gather).
    pixels = np.stack([us, vs], axis=1).astype(np.int32)
    centroid = np.add.reduceat(P, starts, axis=0)[keep] / sizes[keep, None]
    ground = centroid - (centroid @ n + plane[3])[:, None] * n
    return _Segments(
        labels=labs[starts[keep]],
        starts=starts[keep],
        ends=ends[keep],
        pixels=pixels,
        points=P,
        hmin=hmin[keep],
        hmax=hmax[keep],
        extent=extent[keep],
        centroid=centroid,
        ground=ground,
    ), dropped


def _vertical_plane(pts: np.ndarray, up: np.ndarray, cfg: ObjectsConfig) -> bool:
    """Is this point set one flat vertical surface (RMS off its plane < wall_flatness, normal
    within wall_tilt_deg of horizontal)?"""
    sub = pts[:: max(1, len(pts) // 2000)]
    c = sub - sub.mean(axis=0)
    _, sv, vt = np.linalg.svd(c, full_matrices=False)
    rms = float(sv[2] / math.sqrt(max(1, len(sub))))
    tilt = math.degrees(math.asin(min(1.0, abs(float(vt[2] @ up)))))
    return rms < cfg.wall_flatness and tilt <= cfg.wall_tilt_deg


def _segment_regions(
    depth: np.ndarray, rgb: np.ndarray, intrinsics: Intrinsics, remaining: np.ndarray, seg: SegmentConfig, min_points: int
) -> np.ndarray:
    """segment_grid over the remaining pixels, one call per separate region (same labels as one call).

    Eq. 2.2 links pixels at most r = floor(sqrt(tau_p2) * tau_px) pixels apart. A pixel with at
    most M1 other remaining pixels in its (2r+1)^2 window cannot be a core point; every segment
    is core points linked within r plus border points within r of a core. So the "possible core"
    pixels, dilated by r, split into connected regions that can never share a segment; each
    region's bounding window is segmented alone with its own pixels as the mask. Same segments
    as one call over the frame, but the floor speckle between objects is not scanned; labels
    are renumbered to be unique over the frame.
    """
    r = max(1, int(math.floor(math.sqrt(seg.tau_p2) * max(seg.tau_phi_px, seg.tau_psi_px))))
    h, w = remaining.shape
    m8 = remaining.view(np.uint8) if remaining.dtype == bool else remaining.astype(np.uint8)
    if (2 * r + 1) ** 2 < 256:  # the window count fits in uint8
        count = cv2.boxFilter(m8, -1, (2 * r + 1, 2 * r + 1), normalize=False, borderType=cv2.BORDER_CONSTANT)
    else:
        count = cv2.boxFilter(m8, cv2.CV_32F, (2 * r + 1, 2 * r + 1), normalize=False, borderType=cv2.BORDER_CONSTANT)
    dense = (remaining & (count > seg.m1 + 1)).astype(np.uint8)
    grown = cv2.dilate(dense, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    # connectedComponents + find_objects: the same windows as connectedComponentsWithStats, several times faster.
    _, comp = cv2.connectedComponents(grown, connectivity=8, ltype=cv2.CV_32S)
    labels = np.full((h, w), -1, dtype=np.int32)
    offset = 0
    for k, win in enumerate(scipy.ndimage.find_objects(comp), start=1):
        if win is None:
            continue
        mask_k = remaining[win] & (comp[win] == k)
        if int(np.count_nonzero(mask_k)) < min_points:
            continue
        y, x = win[0].start, win[1].start
        bh, bw = mask_k.shape
        sub = segment_grid(depth[win], rgb[win], _crop(intrinsics, x, y, bw, bh), seg, mask=mask_k)
        keep = sub >= 0
        if keep.any():
            labels[win][keep] = sub[keep] + offset
            offset += int(sub.max()) + 1
    return labels


def _crop(i: Intrinsics, x: int, y: int, w: int, h: int) -> Intrinsics:
    """Intrinsics of the (x, y, w, h) window (principal point shifted)."""
    return type(i)(fx=i.fx, fy=i.fy, cx=i.cx - x, cy=i.cy - y, width=w, height=h)


# --------------------------------------------------------------------------- the chosen object's cloud


def _disc(w: np.ndarray) -> tuple[np.ndarray, float]:
    cx = w[:, :2].mean(axis=0)
    return cx, float(np.percentile(np.linalg.norm(w[:, :2] - cx, axis=1), 95)) if len(w) else 0.0


def object_cloud(
    candidates, index: int, T_world_camera: np.ndarray | None, merge: bool = True, touch: float = 0.05, contain: float = 0.8
) -> np.ndarray:
    """The selected candidate's points in the world (odometry) frame, z up, with its pieces.

    The segmentation sometimes cuts one object into several candidates (far away, with noisy depth:
    a bucket's inside and outside, a stool's seat and legs; the thesis's Figure 4.3 shows the
    opposite). With ``merge`` another candidate is a piece of the selected object when

    * either's floor centroid lies inside the other's floor disc (95th-percentile radius), or
    * their 3D points come closer than ``touch``, or
    * the smaller one's image box lies (``contain`` of its area) inside the larger one's and its
      floor centroid is within the larger one's disc + 0.1 m (a piece seen through or under it);

    merged pieces grow the object, and the test repeats (pieces of pieces). Separate floor objects
    stand apart (in our scenes by >= 0.15 m), so they stay out.
    """
    T = np.eye(4) if T_world_camera is None else np.asarray(T_world_camera, float)

    def world(c) -> np.ndarray:
        return np.asarray(c.points, np.float64) @ T[:3, :3].T + T[:3, 3]

    base = world(candidates[index])
    if not merge:
        return base
    from scipy.spatial import cKDTree

    def bbox(c) -> np.ndarray:
        px = np.asarray(c.pixels)
        return np.r_[px.min(axis=0), px.max(axis=0) + 1].astype(float) if len(px) else np.zeros(4)

    def inside(a: np.ndarray, b: np.ndarray) -> float:
        """Share of box a's area inside box b."""
        w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
        h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
        return w * h / max((a[2] - a[0]) * (a[3] - a[1]), 1.0)

    pieces = {j: world(c) for j, c in enumerate(candidates) if j != index and len(c.points)}
    boxes = {j: bbox(candidates[j]) for j in pieces}
    parts, box0 = [base], bbox(candidates[index])
    for _ in range(3):
        grown = False
        whole = np.vstack(parts)
        c0, r0 = _disc(whole)
        tree = cKDTree(whole[:: max(1, len(whole) // 3000)])
        for j in list(pieces):
            w = pieces[j]
            cj, rj = _disc(w)
            dist = float(np.linalg.norm(cj - c0))
            join = dist < max(r0, rj)
            if not join and dist < r0 + rj + touch + 0.3:
                d, _ = tree.query(w[:: max(1, len(w) // 500)], distance_upper_bound=touch)
                join = bool(np.isfinite(d).any())
            if not join and dist < max(r0, rj) + 0.1:
                small, large = (boxes[j], box0) if len(w) <= len(whole) else (box0, boxes[j])
                join = inside(small, large) >= contain
            if join:
                parts.append(w)
                box0 = np.r_[np.minimum(box0[:2], boxes[j][:2]), np.maximum(box0[2:], boxes[j][2:])]
                del pieces[j]
                grown = True
        if not grown:
            break
    return np.vstack(parts)
