"""3D segmentation on the organised RGB-D grid (thesis section 2.3.3).

Density-based connected components in the sensor's spherical coordinates
(pan phi, tilt psi, range rho) with the Eq. 2.2 distance

    d(q, q') = dphi^2 / tau_phi^2 + dpsi^2 / tau_psi^2 + drho^2 / tau_rho^2

and the Eq. 2.3 neighbourhood: q' is a neighbour of q when d <= tau_p1, or when
tau_p1 < d <= tau_p2 and the HSV colours are closer than tau_hsv. A point with
more than M1 neighbours is a core point; segments are the connected components of
core points (core-core neighbour edges), border points join an adjacent core's
segment, everything else is noise (label -1). DBSCAN semantics, as in the thesis.

The search is vectorised over the grid: because tau_phi and tau_psi are a few
pixels' worth of angle, every neighbour lies within a small window of pixel
offsets; each offset is one shifted-array comparison (a loop over ~14 offsets,
using the symmetry d(q, q') = d(q', q)), never a loop over pixels.

Angles: ``angles="grid"`` (default) measures pan/tilt differences in units of the
grid (pixel offset x delta, delta = 1/f the angular resolution at the optical
centre), the equiangular-sensor model of the thesis ("known pan angle
resolution"). ``angles="exact"`` uses phi = atan2(x, z), psi = atan2(y, hypot(x, z))
per pixel; the two agree within a few percent in the middle of the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from pointcog.stage import StageResult, Stopwatch
from pointcog.types import Intrinsics, RGBDFrame

Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class SegmentConfig:
    """Table 2.2 defaults (thesis setting); change by making another config, never in place.

    tau_phi_px / tau_psi_px: tau_phi = tau_phi_px x pan resolution (gamma_1 = 3), likewise tilt.
    tau_rho: range normalisation (m). m1: a core point has MORE than m1 neighbours (itself
    not counted). tau_p1 / tau_p2: strict / loose Eq. 2.2 thresholds. tau_hsv: L2 threshold
    on HSV in [0, 1]^3 (hue difference taken around the circle). min_range / max_range:
    the Kinect range outside which depth readings take no part (m).
    angles: "grid" or "exact" (see module docstring).
    min_segment_points: segments smaller than this are not reported as the hand segment.
    size_weight / near_weight / near_power: hand score = size_weight * (n / n_max)
    + near_weight * (rho_min / rho_med) ** near_power over the segments in the hand box:
    large and close (section 2.3.3, last paragraph; the thesis gives no formula).
    context_margin: the segmentation runs on the hand box grown by this share of its size on
    every side, so that the segment's continuation outside the box (the forearm) is known
    (HandSegment.arm_points); the hand segment itself is the part inside the box.
    score: "thesis" (the size + nearness score above) or "ours": (size_weight * n / n_max +
    near_weight * (rho_min / rho_med) ** ours_near_power) x min(1, inside / inside_share) **
    inside_power, inside being the share of the segment's context-window pixels that lie inside the
    hand box. The hand fills its box and leaves it only through the wrist; the other arm, the torso
    or a wall seen through the box continue well beyond it, and the milder nearness term stops an
    arm in front of the hand from winning by being closer (dev set, ground-truth boxes: wrong
    segment in 3 of 341 pointing frames instead of 12).
    join_gap (ours; 0 = off, the thesis): smaller segments of the box within this 3D distance (m)
    of the chosen one join it (a finger split off the fist by a depth step, see _join_parts).
    arm_join_gap (ours; 0 = off): when the chosen segment does not continue out of the box, the arm
    points are the context-ring pixels of the nearest other segment within this 3D gap (m) of the
    hand (the forearm cut off at the wrist), before the depth fallback below.
    min_arm_points / arm_fallback_depth / arm_fallback_radius (ours, for "arm-axis"): when the
    chosen segment continues into fewer than min_arm_points context pixels (the forearm is
    often a segment of its own: sleeve edge, no depth at the wrist), the arm points are the
    context ring's pixels within arm_fallback_depth (m) of the hand's median depth and within
    arm_fallback_radius (m) of its centroid; 0 turns the fallback off.
    through_resultant / through_inside / through_min_share (ours; 0 = off, the thesis): when the chosen
    segment leaves the box on every side (the mean unit vector from its in-box pixels' centroid to its
    context-ring pixels is shorter than through_resultant: the other arm crossing in front of the hand,
    or the body behind it, not a hand leaving through the wrist), the best-scoring other segment with
    at least through_inside of its context pixels inside the box and at least through_min_share of the
    chosen one's size is taken instead (dev sets 404/606/707, ground-truth boxes: 3 of 742 pointing
    frames change, direction "finger+" 128.6 -> 10.0, 44.3 -> 37.5, 15.5 -> 11.7 deg).
    """

    tau_phi_px: float = 3.0
    tau_psi_px: float = 3.0
    tau_rho: float = 0.05
    m1: int = 10
    tau_p1: float = 0.8
    tau_p2: float = 1.1
    tau_hsv: float = 0.5
    min_range: float = 0.5
    max_range: float = 5.0
    angles: str = "grid"
    min_segment_points: int = 3
    size_weight: float = 1.0
    near_weight: float = 1.0
    near_power: float = 4.0
    context_margin: float = 0.5
    score: str = "thesis"
    inside_share: float = 0.7
    inside_power: float = 2.0
    ours_near_power: float = 1.0
    join_gap: float = 0.0
    arm_join_gap: float = 0.0
    min_arm_points: int = 30
    arm_fallback_depth: float = 0.12
    arm_fallback_radius: float = 0.35
    through_resultant: float = 0.0
    through_inside: float = 0.9
    through_min_share: float = 0.05

    def __post_init__(self) -> None:
        for name in ("tau_phi_px", "tau_psi_px", "tau_rho", "tau_p1", "tau_p2"):
            if not (getattr(self, name) > 0):
                raise ValueError(f"SegmentConfig.{name} must be > 0")
        if self.tau_p2 < self.tau_p1:
            raise ValueError("SegmentConfig.tau_p2 must be >= tau_p1")
        if self.score not in ("thesis", "ours"):
            raise ValueError(f"SegmentConfig.score must be 'thesis' or 'ours', got {self.score!r}")
        if self.angles not in ("grid", "exact"):
            raise ValueError(f"SegmentConfig.angles must be 'grid' or 'exact', got {self.angles!r}")


THESIS = SegmentConfig()
#: Our hand segment choice (score "ours"); the pipeline's default.
OURS = SegmentConfig(score="ours", join_gap=0.06, arm_join_gap=0.1, through_resultant=0.45)


# --------------------------------------------------------------------------- grid helpers


def _hsv01(rgb: np.ndarray) -> np.ndarray:
    """(H,W,3) uint8 RGB -> float32 HSV with every channel in [0, 1) (OpenCV's full-range hue: 256 steps)."""
    if rgb.size == 0:
        return np.zeros(rgb.shape, dtype=np.float32)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
    hsv *= np.array([1.0 / 256.0, 1.0 / 255.0, 1.0 / 255.0], dtype=np.float32)
    return hsv


def _window(x0: int, y0: int, x1: int, y1: int, intr: Intrinsics, cfg: SegmentConfig) -> tuple[np.ndarray, np.ndarray]:
    """Pan/tilt (radians) of every pixel of the window, per ``cfg.angles``."""
    u = np.arange(x0, x1, dtype=np.float64)
    v = np.arange(y0, y1, dtype=np.float64)
    if cfg.angles == "grid":
        phi = np.broadcast_to(((u - intr.cx) / intr.fx)[None, :], (y1 - y0, x1 - x0))
        psi = np.broadcast_to(((v - intr.cy) / intr.fy)[:, None], (y1 - y0, x1 - x0))
        return phi, psi
    xn = ((u - intr.cx) / intr.fx)[None, :]
    yn = ((v - intr.cy) / intr.fy)[:, None]
    phi = np.broadcast_to(np.arctan(xn), (y1 - y0, x1 - x0))
    psi = np.arctan2(yn, np.sqrt(xn * xn + 1.0))
    return phi, np.broadcast_to(psi, (y1 - y0, x1 - x0))


def _offsets(cfg: SegmentConfig, step_u: float, step_v: float) -> list[tuple[int, int]]:
    """Half of the pixel offsets (du, dv) whose angular part of Eq. 2.2 can be <= tau_p2.

    step_u / step_v: the smallest angular step of one pixel, in units of the resolution delta
    (1 for "grid"; below 1 off-centre for "exact"). Only one of (du, dv) / (-du, -dv) is listed.
    """
    ru = math.sqrt(cfg.tau_p2) * cfg.tau_phi_px / step_u
    rv = math.sqrt(cfg.tau_p2) * cfg.tau_psi_px / step_v
    out = []
    for dv in range(0, int(math.floor(rv)) + 1):
        for du in range(-int(math.floor(ru)), int(math.floor(ru)) + 1):
            if dv == 0 and du <= 0:
                continue
            a = (du * step_u / cfg.tau_phi_px) ** 2 + (dv * step_v / cfg.tau_psi_px) ** 2
            if a <= cfg.tau_p2 + 1e-9:
                out.append((du, dv))
    return out


def box_pixels(box: Box | None, h: int, w: int) -> tuple[int, int, int, int] | None:
    """Integer window [x0, x1) x [y0, y1) covering a float xyxy box, clipped to the image; None if empty."""
    if box is None:
        return 0, 0, w, h
    try:
        bx0, by0, bx1, by1 = (float(b) for b in box)
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(b) for b in (bx0, by0, bx1, by1)):
        return None
    x0, y0 = max(0, int(math.floor(min(bx0, bx1)))), max(0, int(math.floor(min(by0, by1))))
    x1, y1 = min(w, int(math.ceil(max(bx0, bx1))) + 1), min(h, int(math.ceil(max(by0, by1))) + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


# --------------------------------------------------------------------------- segmentation


def segment_grid(
    depth: np.ndarray,
    rgb: np.ndarray,
    intrinsics: Intrinsics,
    config: SegmentConfig = THESIS,
    region: Box | None = None,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 2.2/2.3 density-based segmentation of an organised RGB-D frame.

    Returns (H,W) int32 labels 0..K-1 numbered by decreasing size, -1 for no segment (invalid
    depth, outside ``region`` (xyxy pixels) or ``mask`` (True = takes part), noise).
    Never raises on blank, NaN or inf depth: such pixels are invalid.
    """
    depth = np.asarray(depth)
    h, w = depth.shape[:2]
    labels_full = np.full((h, w), -1, dtype=np.int32)
    win = box_pixels(region, h, w)
    if win is None or h == 0 or w == 0:
        return labels_full
    x0, y0, x1, y1 = win
    cfg = config
    z = np.asarray(depth[y0:y1, x0:x1], dtype=np.float32)
    valid = np.isfinite(z) & (z > 0)
    if mask is not None:
        valid &= np.asarray(mask[y0:y1, x0:x1], dtype=bool)
    z = np.where(valid, z, np.float32(0.0))
    # rho = |p| = z * sqrt(1 + xn^2 + yn^2) for a pinhole camera.
    xn = ((np.arange(x0, x1, dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx))[None, :]
    yn = ((np.arange(y0, y1, dtype=np.float32) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy))[:, None]
    rho = z * np.sqrt(np.float32(1.0) + xn * xn + yn * yn)
    valid &= (rho >= cfg.min_range) & (rho <= cfg.max_range)
    if valid.sum() < 2:
        return labels_full
    hh, ww = z.shape
    # Invalid pixels get rho = NaN: every comparison with them is False, so no validity masks per offset.
    rho_n = np.where(valid, rho / np.float32(cfg.tau_rho), np.float32(np.nan)).astype(np.float32)
    hsv = _hsv01(np.ascontiguousarray(np.asarray(rgb[y0:y1, x0:x1], dtype=np.uint8)))

    delta_u, delta_v = 1.0 / intrinsics.fx, 1.0 / intrinsics.fy
    if cfg.angles == "grid":
        step_u = step_v = 1.0
        phi_n = psi_n = None
    else:
        phi, psi = _window(x0, y0, x1, y1, intrinsics, cfg)
        phi_n = (phi / (cfg.tau_phi_px * delta_u)).astype(np.float32)
        psi_n = (psi / (cfg.tau_psi_px * delta_v)).astype(np.float32)
        step_u = float(np.min(np.abs(np.diff(phi, axis=1)))) / delta_u if ww > 1 else 1.0
        step_v = float(np.min(np.abs(np.diff(psi, axis=0)))) / delta_v if hh > 1 else 1.0
        step_u, step_v = max(step_u, 0.25), max(step_v, 0.25)
    offsets = [(du, dv) for du, dv in _offsets(cfg, step_u, step_v) if abs(du) < ww and dv < hh]
    if not offsets:
        return labels_full
    grid = _Grid(hh, ww, max(abs(du) for du, _ in offsets), max(dv for _, dv in offsets))
    rho_f = grid.flat(rho_n, np.nan)
    hsv_f = [grid.flat(hsv[..., c], 0.0) for c in range(3)]
    ang_f = None if phi_n is None or psi_n is None else (grid.flat(phi_n, 0.0), grid.flat(psi_n, 0.0))
    n = grid.n
    p1, p2, thsv2 = np.float32(cfg.tau_p1), np.float32(cfg.tau_p2), np.float32(cfg.tau_hsv**2)
    count: np.ndarray = np.zeros(grid.size, dtype=np.uint8 if 2 * len(offsets) < 255 else np.int32)  # <= 2 x len(offsets)
    dr = np.empty(n, dtype=np.float32)
    adj: list[tuple[int, int, int, np.ndarray]] = []  # (du, dv, flat step k, neighbours of A = [0, n) at A + k)
    for du, dv in offsets:
        k = grid.step(du, dv)
        np.subtract(rho_f[:n], rho_f[k : k + n], out=dr)
        if ang_f is None:
            # Angular part of Eq. 2.2 is a constant per offset: compare |drho| with thresholds.
            c = (du / cfg.tau_phi_px) ** 2 + (dv / cfg.tau_psi_px) ** 2
            np.abs(dr, out=dr)
            t2 = np.float32(math.sqrt(max(cfg.tau_p2 - c, 0.0)))
            if c <= cfg.tau_p1:
                t1 = np.float32(math.sqrt(cfg.tau_p1 - c))
                nb = dr <= t1
                if t2 > t1:  # the band t1 < |drho| <= t2: nb is a subset of |drho| <= t2
                    loose = dr <= t2
                    loose ^= nb
                else:
                    loose = None
            else:
                nb = None
                loose = dr <= t2
        else:
            dp = ang_f[0][:n] - ang_f[0][k : k + n]
            dt = ang_f[1][:n] - ang_f[1][k : k + n]
            d = dr * dr + dp * dp + dt * dt
            nb = d <= p1
            loose = (d > p1) & (d <= p2)
        if loose is not None:
            n_loose = int(np.count_nonzero(loose))
            if n_loose * 4 > n:  # dense: the colour test on the whole shifted views
                close = _hsv_close(hsv_f, slice(0, n), slice(k, k + n), thsv2)
                close &= loose
                nb = close if nb is None else (nb | close)
            elif n_loose:
                idx = np.flatnonzero(loose)
                close = _hsv_close(hsv_f, idx, idx + k, thsv2)
                if nb is None:
                    nb = np.zeros(n, dtype=bool)
                nb[idx[close]] = True
        if nb is None or not nb.any():
            continue
        count[:n] += nb
        count[k : k + n] += nb
        adj.append((du, dv, k, nb))

    core = count > cfg.m1  # only valid pixels have neighbours
    n_core = int(np.count_nonzero(core))
    if n_core == 0:
        return labels_full
    lab_f = _components(grid, core, adj)
    _borders(lab_f, core, adj, n)
    # Renumber by decreasing size (ties: the segment whose first core pixel comes first in raster order).
    n_comp = int(lab_f.max()) + 1
    sizes = np.bincount(lab_f + 1, minlength=n_comp + 1)[1:]
    first = np.full(n_comp, grid.size, dtype=np.int64)
    core_idx = np.flatnonzero(core)
    np.minimum.at(first, lab_f[core_idx], core_idx)
    order = np.lexsort((first, -sizes))
    remap = np.empty(n_comp + 1, dtype=np.int32)
    remap[0] = -1
    remap[order + 1] = np.arange(n_comp, dtype=np.int32)
    out = grid.window(remap[lab_f + 1])
    labels_full[y0:y1, x0:x1] = out
    return labels_full


class _Grid:
    """The window as one flat array with pad columns on the right and pad rows below, so that every
    pixel offset (du, dv) of the half-window is one flat step k = dv * stride + du > 0 and the pairs
    (q, q') of that offset are the contiguous slices [0, n) and [k, k + n); pairs that leave the
    window land on padding (NaN range, so they are never neighbours)."""

    def __init__(self, hh: int, ww: int, pad_u: int, pad_v: int) -> None:
        self.hh, self.ww = hh, ww
        self.stride = ww + pad_u
        self.n = hh * self.stride
        self.size = (hh + pad_v + 1) * self.stride

    def step(self, du: int, dv: int) -> int:
        return dv * self.stride + du

    def flat(self, a: np.ndarray, fill: float) -> np.ndarray:
        out = np.full(self.size, fill, dtype=np.float32)
        self.window(out)[...] = a
        return out

    def window(self, f: np.ndarray) -> np.ndarray:
        return f[: self.n].reshape(self.hh, self.stride)[:, : self.ww]


def _hsv_close(hsv_f: list[np.ndarray], ia, ib, thsv2: np.float32) -> np.ndarray:
    """||c(q) - c(q')|| <= tau_hsv for the pixel pairs (ia, ib) (slices or index arrays), hue around
    the circle; the same float32 arithmetic as the squared-L2 of the HSV difference."""
    h = np.abs(hsv_f[0][ia] - hsv_f[0][ib])
    np.minimum(h, np.float32(1.0) - h, out=h)
    h *= h
    s = hsv_f[1][ia] - hsv_f[1][ib]
    s *= s
    h += s
    np.subtract(hsv_f[2][ia], hsv_f[2][ib], out=s)
    s *= s
    h += s
    return h <= thsv2


def _components(grid: _Grid, core: np.ndarray, adj: list) -> np.ndarray:
    """Connected components of the core points over core-core neighbour edges: flat int32 labels
    (-1 for non-core), numbered from 0 in no particular order.

    First pass: "good" core points, those joined to each of their 4-adjacent core points by a
    (1, 0) / (0, 1) neighbour edge; any two adjacent good points are joined, so a 4-connected
    labelling of the good points (cv2) gives parts of true components (nearly whole surfaces).
    The other core points are nodes of their own; every edge between two different first-pass
    nodes then goes into a small sparse connected-components pass. Edge tests on the sparse sets
    (the other core points, the neighbour pairs whose nodes differ) are gathers.
    """
    n = grid.n
    bad = np.zeros(grid.size, dtype=bool)
    for du, dv, k, nb in adj:
        if (du, dv) in ((1, 0), (0, 1)):
            miss = core[:n] & core[k : k + n]
            miss &= ~nb
            bad[:n] |= miss
            bad[k : k + n] |= miss
    good = core & ~bad
    n_first, first = cv2.connectedComponents(good.view(np.uint8).reshape(-1, grid.stride), connectivity=4, ltype=cv2.CV_32S)
    comp = first.reshape(-1)
    lone = np.flatnonzero(core & bad)
    comp[lone] = np.arange(n_first, n_first + lone.size, dtype=np.int32)
    n_nodes = n_first + lone.size
    # Hook each other core point onto the node of a point it is joined to that is already in a
    # first-pass part (a union, so still exact); a few rounds reach the points two or three
    # edges in. The remaining edges between different nodes are then few.
    loose = np.zeros(grid.size, dtype=bool)
    loose[lone] = True
    todo = lone
    for _ in range(3):
        if todo.size == 0:
            break
        to = np.full(todo.size, -1, dtype=np.int32)
        for _, _, k, nb in adj:
            j = todo + k  # todo < n: core points lie in the window
            m = nb[todo] & core[j] & ~loose[j]
            m &= to < 0
            to[m] = comp[j[m]]
            j = todo - k
            ok = j >= 0
            j = np.where(ok, j, 0)
            m = ok & nb[j] & core[j] & ~loose[j]
            m &= to < 0
            to[m] = comp[j[m]]
        hooked = to >= 0
        if not hooked.any():
            break
        comp[todo[hooked]] = to[hooked]
        loose[todo[hooked]] = False
        todo = todo[~hooked]
    ra, rb = [], []
    for _, _, k, nb in adj:
        ca, cb = comp[:n], comp[k : k + n]
        cross = ca != cb
        cross &= nb
        i = np.flatnonzero(cross)  # includes core / non-core pairs (node 0): dropped next
        if i.size:
            i = i[core[i] & core[i + k]]
            if i.size:
                ra.append(ca[i])
                rb.append(cb[i])
    if ra:
        r = np.concatenate(ra)
        c = np.concatenate(rb)
        graph = scipy.sparse.csr_matrix((np.ones(r.size, dtype=np.int8), (r, c)), shape=(n_nodes, n_nodes))
        _, cc = scipy.sparse.csgraph.connected_components(graph, directed=False)
        cc = cc.astype(np.int32)
    else:
        cc = np.arange(n_nodes, dtype=np.int32)
    # First-pass label 0 is the background (non-core); the components are numbered 0.. in any order.
    present = np.zeros(int(cc.max()) + 1, dtype=bool)
    present[cc[1:]] = True
    lut = (np.cumsum(present) - 1).astype(np.int32)[cc]
    lut[0] = -1
    return lut[comp]


def _borders(lab: np.ndarray, core: np.ndarray, adj: list, n: int) -> None:
    """Non-core neighbours of a core point take that core's segment: the first core neighbour in
    offset order (for each offset, q takes q' before q' takes q), in place on the flat labels.
    Only the non-core points with a neighbour are visited (a sparse set: segment rims)."""
    has = np.zeros(lab.size, dtype=bool)
    for _, _, k, nb in adj:
        has[:n] |= nb
        has[k : k + n] |= nb
    cand = np.flatnonzero(has & ~core)
    if cand.size == 0:
        return
    got = np.full(cand.size, -1, dtype=np.int32)
    in_a = cand < n  # the candidate can be the first point (q) of a pair ...
    ia = np.where(in_a, cand, 0)
    for _, _, k, nb in adj:
        # q = candidate, q' = candidate + k
        j = ia + k
        m = in_a & nb[ia] & core[j] & (got < 0)
        got[m] = lab[j[m]]
        # q' = candidate, q = candidate - k
        j = cand - k
        ok = j >= 0
        jj = np.where(ok, j, 0)
        m = ok & nb[np.minimum(jj, n - 1)] & (jj < n) & core[jj] & (got < 0)
        got[m] = lab[jj[m]]
    lab[cand] = got


# --------------------------------------------------------------------------- hand segment


def _backproject_window(z: np.ndarray, x0: int, y0: int, intr: Intrinsics) -> np.ndarray:
    """(h,w,3) camera-frame points of a depth window whose top-left pixel is (x0, y0)."""
    hh, ww = z.shape
    u = (np.arange(x0, x0 + ww, dtype=np.float64) - intr.cx) / intr.fx
    v = (np.arange(y0, y0 + hh, dtype=np.float64) - intr.cy) / intr.fy
    return np.stack([u[None, :] * z, v[:, None] * z, z], axis=-1)


@dataclass(frozen=True, kw_only=True)
class HandSegment(StageResult):
    """The 3D hand segment (camera optical frame) chosen in the hand box.

    points (N,3) metres, pixels (N,2) int (u, v), labels: the (H,W) segment labels of the
    hand-box window (-1 elsewhere), label: the chosen segment's label, box_3d: (2,3) min/max
    corners of the segment's points, n_segments: how many segments the box held.
    """

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int32))
    labels: np.ndarray | None = None
    label: int = -1
    box_3d: np.ndarray | None = None
    n_segments: int = 0
    arm_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: For the colour-image finger of direction "finger+": the frame's rgb (H,W,3) and depth (H,W)
    #: (references, no copy), its intrinsics and the hand box in pixels (x0, y0, x1, y1).
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    intrinsics: Intrinsics | None = None
    box: tuple[int, int, int, int] | None = None


def _join_parts(sub: np.ndarray, chosen: np.ndarray, pts: np.ndarray, sizes: np.ndarray, cfg: SegmentConfig, fx: float) -> np.ndarray:
    """The chosen segment plus the smaller segments of the box that come within cfg.join_gap (m, 3D) of it.

    A finger that points away from the camera leaves the fist with a depth step larger than
    tau_rho and becomes a segment of its own, touching the fist in the image; without it the hand
    segment has no finger. Up to two rounds (a finger split in two). Candidates are the segments
    inside a join_gap-wide image band around the current part; the 3D test is a KD-tree query.
    """
    import scipy.spatial

    out = chosen.copy()
    zc = float(np.median(pts[out][:, 2]))
    r = max(2, int(math.ceil(cfg.join_gap * fx / max(zc, 1e-3))))
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    limit = sizes[sub[chosen][0]] if chosen.any() else 0
    for _ in range(2):
        band = cv2.dilate(out.view(np.uint8), ker).astype(bool) & ~out & (sub >= 0)
        cand = [c for c in np.unique(sub[band]) if sizes[c] <= limit]
        if not cand:
            break
        tree = scipy.spatial.cKDTree(pts[out & cv2.dilate(band.view(np.uint8), ker).astype(bool)])
        grew = False
        for c in cand:
            part = sub == c
            d, _ = tree.query(pts[part & band], k=1, distance_upper_bound=cfg.join_gap)
            if np.isfinite(d).any():
                out |= part
                grew = True
        if not grew:
            break
    return out


def _arm_segment(
    frame: RGBDFrame,
    labels: np.ndarray,
    ctx: tuple[int, int, int, int],
    box: tuple[int, int, int, int],
    best: int,
    hand: np.ndarray,
    arm: np.ndarray,
    cfg: SegmentConfig,
) -> np.ndarray:
    """The forearm as the context-ring part of another segment that comes within arm_join_gap (m, 3D)
    of the hand (the nearest such segment with at least min_arm_points ring pixels); ``arm`` if none."""
    import scipy.spatial

    gx0, gy0, gx1, gy1 = ctx
    x0, y0, x1, y1 = box
    lab = labels[gy0:gy1, gx0:gx1].copy()
    lab[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0] = -1
    lab[lab == best] = -1
    rv, ru = np.nonzero(lab >= 0)
    if rv.size < cfg.min_arm_points:
        return arm
    z = frame.depth[rv + gy0, ru + gx0].astype(np.float64)
    k = frame.intrinsics
    ring = np.stack([(ru + gx0 - k.cx) / k.fx * z, (rv + gy0 - k.cy) / k.fy * z, z], axis=1)
    ids = lab[rv, ru]
    d, _ = scipy.spatial.cKDTree(hand).query(ring, k=1, distance_upper_bound=cfg.arm_join_gap)
    near = np.isfinite(d)
    if not near.any():
        return arm
    best_id, best_d = None, np.inf
    for c in np.unique(ids[near]):
        m = ids == c
        if m.sum() >= cfg.min_arm_points and float(d[m].min()) < best_d:
            best_id, best_d = c, float(d[m].min())
    return arm if best_id is None else ring[ids == best_id]


def _not_through(
    ctx: np.ndarray,
    box: tuple[int, int, int, int],
    best: int,
    score: np.ndarray,
    sizes: np.ndarray,
    ctx_sizes: np.ndarray,
    cfg: SegmentConfig,
) -> int:
    """``best``, or the best-scoring segment that lies (nearly) all inside the box when ``best`` continues
    out of the box on every side (the mean unit vector from its in-box centroid to its context-ring
    pixels shorter than cfg.through_resultant): the other arm in front of the hand or the body behind it,
    not a hand that leaves its box through the wrist."""
    x0, y0, x1, y1 = box
    v, u = np.nonzero(ctx == best)
    inb = (u >= x0) & (u < x1) & (v >= y0) & (v < y1)
    if inb.sum() == 0 or (~inb).sum() < cfg.min_arm_points:
        return best
    c = np.array([u[inb].mean(), v[inb].mean()])
    q = np.stack([u[~inb], v[~inb]], axis=1) - c
    q = q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-9)
    if float(np.linalg.norm(q.mean(axis=0))) >= cfg.through_resultant:
        return best
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = sizes / np.maximum(ctx_sizes, 1.0)
    ok = np.isfinite(score) & (inside >= cfg.through_inside) & (sizes >= cfg.through_min_share * sizes[best])
    ok[best] = False
    if not ok.any():
        return best
    return int(np.flatnonzero(ok)[np.argmax(score[ok])])


def _fail(reason: str, ms: float = 0.0, labels: np.ndarray | None = None, n: int = 0) -> HandSegment:
    return HandSegment(found=False, reason=reason, ms=ms, labels=labels, n_segments=n)


def run(frame: RGBDFrame, hand_box: Box | None, config: SegmentConfig = THESIS) -> HandSegment:
    """The hand segment: the segment in the hand box's 3D volume that is largest and closest.

    Score per segment = size_weight * n / n_max + near_weight * rho_min / rho_median(segment),
    rho_min being the nearest median range of any segment in the box; the best score wins.
    Depth outside [min_range, max_range] takes no part. found=False (with a reason) for no
    box, a box outside the image, a box without valid depth, or no segment.
    """
    with Stopwatch() as sw:
        result = _run(frame, hand_box, config)
    return HandSegment(**{**result.__dict__, "ms": sw.ms})


def _run(frame: RGBDFrame, hand_box: Box | None, cfg: SegmentConfig) -> HandSegment:
    if hand_box is None:
        return _fail("no hand box")
    h, w = frame.depth.shape
    win = box_pixels(hand_box, h, w)
    if win is None:
        return _fail(f"hand box {tuple(hand_box)} is outside the {w}x{h} image or malformed")
    x0, y0, x1, y1 = win
    z = frame.depth[y0:y1, x0:x1]
    ok = np.isfinite(z) & (z >= cfg.min_range * 0.8) & (z <= cfg.max_range)
    if not ok.any():
        return _fail("no valid depth in the hand box")
    if ok.sum() < cfg.m1 + 2:
        return _fail(f"only {int(ok.sum())} valid depth pixels in the hand box")
    mx = int(round(cfg.context_margin * (x1 - x0)))
    my = int(round(cfg.context_margin * (y1 - y0)))
    gx0, gy0, gx1, gy1 = max(0, x0 - mx), max(0, y0 - my), min(w, x1 + mx), min(h, y1 + my)
    labels = segment_grid(frame.depth, frame.rgb, frame.intrinsics, cfg, region=(gx0, gy0, gx1 - 1, gy1 - 1))
    sub = labels[y0:y1, x0:x1]
    n_seg = int(sub.max()) + 1
    if n_seg <= 0:
        return _fail("no segment in the hand box (all noise)", labels=labels)
    pts = _backproject_window(np.where(np.isfinite(z), z, 0).astype(np.float64), x0, y0, frame.intrinsics)
    rho = np.linalg.norm(pts, axis=-1).ravel()
    flat = sub.ravel()
    keep = flat >= 0
    sizes = np.bincount(flat[keep], minlength=n_seg).astype(np.float64)
    present = np.flatnonzero(sizes > 0)
    med = np.full(n_seg, np.inf)
    order = np.argsort(flat[keep], kind="stable")
    r_sorted, l_sorted = rho[keep][order], flat[keep][order]
    starts = np.searchsorted(l_sorted, present)
    ends = np.searchsorted(l_sorted, present, side="right")
    for k, s0, s1 in zip(present, starts, ends):  # one median per segment present (a handful)
        med[k] = np.median(r_sorted[s0:s1])
    big = sizes >= cfg.min_segment_points
    if not big.any():
        return _fail(f"segments in the hand box have fewer than {cfg.min_segment_points} points", labels=labels, n=len(present))
    ctx = labels[gy0:gy1, gx0:gx1].ravel()
    ctx_sizes = np.bincount(ctx[ctx >= 0], minlength=n_seg)[:n_seg].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        if cfg.score == "thesis":
            score = cfg.size_weight * sizes / sizes[big].max() + cfg.near_weight * (med[big].min() / med) ** cfg.near_power
        else:
            inside = np.clip(sizes / np.maximum(ctx_sizes, 1.0) / cfg.inside_share, 0.0, 1.0)
            near = (med[big].min() / med) ** cfg.ours_near_power
            score = (cfg.size_weight * sizes / sizes[big].max() + cfg.near_weight * near) * inside**cfg.inside_power
    score[~big] = -np.inf
    best = int(np.argmax(score))
    if cfg.through_resultant > 0:
        best = _not_through(labels[gy0:gy1, gx0:gx1], (x0 - gx0, y0 - gy0, x1 - gx0, y1 - gy0), best, score, sizes, ctx_sizes, cfg)
    chosen = sub == best
    if cfg.join_gap > 0 and n_seg > 1:
        chosen = _join_parts(sub, chosen, pts, sizes, cfg, frame.intrinsics.fx)
    vs, us = np.nonzero(chosen)
    seg_pts = pts[vs, us].astype(np.float64)
    pix = np.stack([us + x0, vs + y0], axis=1).astype(np.int32)
    grown = labels[gy0:gy1, gx0:gx1] == best
    grown[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0] = False
    gv, gu = np.nonzero(grown)
    gz = frame.depth[gv + gy0, gu + gx0].astype(np.float64)
    cam = frame.intrinsics
    arm = np.stack([(gu + gx0 - cam.cx) / cam.fx * gz, (gv + gy0 - cam.cy) / cam.fy * gz, gz], axis=1)
    if len(arm) < cfg.min_arm_points and cfg.arm_join_gap > 0:
        arm = _arm_segment(frame, labels, (gx0, gy0, gx1, gy1), (x0, y0, x1, y1), best, seg_pts, arm, cfg)
    if len(arm) < cfg.min_arm_points and cfg.arm_fallback_depth > 0:
        # The forearm is often a segment of its own (sleeve edge, missing depth at the wrist): take the
        # context ring's valid pixels near the hand in depth and in 3D instead.
        ring = np.ones((gy1 - gy0, gx1 - gx0), dtype=bool)
        ring[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0] = False
        zr = frame.depth[gy0:gy1, gx0:gx1].astype(np.float64)
        zh = float(np.median(seg_pts[:, 2]))
        ok_r = ring & np.isfinite(zr) & (np.abs(zr - zh) < cfg.arm_fallback_depth)
        rv, ru = np.nonzero(ok_r)
        rz = zr[rv, ru]
        cand = np.stack([(ru + gx0 - cam.cx) / cam.fx * rz, (rv + gy0 - cam.cy) / cam.fy * rz, rz], axis=1)
        cand = cand[np.linalg.norm(cand - seg_pts.mean(axis=0), axis=1) < cfg.arm_fallback_radius]
        if len(cand) >= cfg.min_arm_points:
            arm = cand
    n_seg = len(present)
    return HandSegment(
        found=True,
        points=seg_pts,
        pixels=pix,
        labels=labels,
        label=best,
        box_3d=np.stack([seg_pts.min(axis=0), seg_pts.max(axis=0)]),
        n_segments=n_seg,
        arm_points=arm,
        rgb=frame.rgb,
        depth=frame.depth,
        intrinsics=frame.intrinsics,
        box=(x0, y0, x1, y1),
    )
