"""Global shape descriptors of one object's point cloud (thesis 4.3.1-4.3.2).

``dsa``: the Deformable Sphere Approximation. The cloud is centred on its mean
and expressed in spherical coordinates about the object's vertical axis
(pan f1 in [-pi, pi] about ``up``, tilt f2 in [-pi/2, pi/2] from the horizontal
plane). A sphere of radius rho0 is deformed by the points' radial distances on a
pan x tilt grid (Eq. 4.1), the deformed sphere is expanded in a double
trigonometric Fourier series with H1 x H2 harmonics (Eq. 4.2-4.5) and the
descriptor is the squared norm of every coefficient 4-vector z (Eq. 4.6).

Choices (the thesis leaves them open):

* grid cells with several points keep the largest radius (the outer envelope a
  view sees; interior noise points never win), empty cells stay rho0 (Eq. 4.1);
* rho0 is absolute, 0.1 m by default, and r is not normalised: the descriptor
  keeps the object's size, which separates our classes (a bucket and a trash can
  differ mostly in size). rho0 weights the "seen / not seen" silhouette on the
  sphere against the radial shape;
* pan is measured about ``up`` (world z for objects standing on the floor), so
  a rotation about the vertical only shifts the phase of the pan harmonics:
  (z1, z2) and (z3, z4) rotate by h1 * angle and z^T z is unchanged;
* grid 64 x 32 (cell 5.6 deg) with H1 = H2 = 8: the highest pan harmonic still
  has 8 cells per period, fine enough for 500-20000 point clouds;
* integrals of Eq. 4.5 are Riemann sums at the cell centres (plain df1 df2, as
  written), i.e. four matrix products of the grid with precomputed bases.

``d2``: a shape distribution (Osada et al.) for comparison: a histogram of the
distances between seeded random point pairs on absolute bins (size kept), a
histogram of heights above the lowest point, and four yaw-invariant extents
(height, the two horizontal principal spreads, the largest horizontal radius).

``dsa+d2``: both vectors concatenated (an addition: on our recognition suite the two
disagree on different objects, and unknown objects that look like a learned class to
one descriptor rarely do to both; see ``pointcog eval recognition``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from pointcog.stage import StageResult, Stopwatch

DESCRIPTORS: tuple[str, ...] = ("dsa", "d2", "dsa+d2")


@dataclass(frozen=True)
class DescriptorConfig:
    method: str = "dsa"
    h1: int = 8  # pan harmonics (Eq. 4.2)
    h2: int = 8  # tilt harmonics
    grid: tuple[int, int] = (64, 32)  # (n_pan, n_tilt) cells of the deformation map (Eq. 4.1)
    rho0: float = 0.1  # metres, absolute (see the module docstring)
    max_points: int = 4000  # deterministic stride subsampling above this
    seed: int = 0  # for the random pairs of d2
    d2_pairs: int = 4000
    d2_bins: int = 32
    d2_max: float = 1.6  # metres: the d2 histogram covers [0, d2_max]
    height_bins: int = 8
    height_max: float = 1.2  # metres
    # DSA addition (0 = the thesis's map): close holes in the deformation map this many times. A sparse
    # cloud (a far object, a few hundred points) leaves cells of its visible surface empty, which Eq. 4.1
    # sets to rho0 as if nothing were there; each pass gives an empty cell with at least ``fill_min`` of
    # its 8 neighbours occupied the mean of those neighbours (pan wraps round).
    fill: int = 0
    fill_min: int = 4

    def __post_init__(self) -> None:
        if self.method not in DESCRIPTORS:
            raise ValueError(f"DescriptorConfig.method must be one of {DESCRIPTORS}, got {self.method!r}")
        if self.h1 < 1 or self.h2 < 1:
            raise ValueError(f"DescriptorConfig harmonics must be >= 1, got {self.h1} x {self.h2}")
        if self.grid[0] < 2 * self.h1 or self.grid[1] < 2 * self.h2:
            raise ValueError(f"DescriptorConfig.grid {self.grid} is too coarse for {self.h1} x {self.h2} harmonics")
        if not np.isfinite(self.rho0) or self.rho0 < 0:
            raise ValueError(f"DescriptorConfig.rho0 must be a finite length >= 0, got {self.rho0}")

    @property
    def length(self) -> int:
        """Length of the vector this configuration produces."""
        if self.method == "dsa":
            return self.h1 * self.h2
        if self.method == "dsa+d2":
            return self.h1 * self.h2 + self.d2_bins + self.height_bins + 4
        return self.d2_bins + self.height_bins + 4


@dataclass(frozen=True, kw_only=True)
class Descriptor(StageResult):
    vector: np.ndarray | None = None
    method: str = "dsa"


# ---------------------------------------------------------------- geometry helpers
def _frame(up: np.ndarray | None) -> np.ndarray:
    """Rows: an orthonormal basis (x, y, up) whose third axis is ``up``."""
    if up is None:
        return np.eye(3)
    u = np.asarray(up, dtype=np.float64).reshape(3)
    n = np.linalg.norm(u)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"up must be a finite non-zero 3-vector, got {up!r}")
    u = u / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - u * (helper @ u)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(u, x), u])


def _clean(points: np.ndarray, config: DescriptorConfig) -> tuple[np.ndarray | None, str]:
    """Finite (N,3) float64 points, stride-subsampled to ``max_points``, or a reason."""
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] != 3:
        return None, f"points must be an (N,3) array, got shape {p.shape}"
    if len(p) > config.max_points:  # stride first: cheap, deterministic, keeps the spatial spread
        p = p[np.linspace(0, len(p) - 1, config.max_points).astype(np.int64)]
    p = p.astype(np.float64, copy=False)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < 2:
        return None, f"too few finite points ({len(p)})"
    if np.ptp(p, axis=0).max() < 1e-9:
        return None, "all points coincide"
    return p, ""


@functools.lru_cache(maxsize=16)
def _bases(n_pan: int, n_tilt: int, h1: int, h2: int) -> tuple[np.ndarray, ...]:
    """Cell-centre cos/sin bases of Eq. 4.4 with the Eq. 4.5 factor 2/pi^2 * df1 * df2 folded in."""
    f1 = -np.pi + (np.arange(n_pan) + 0.5) * (2 * np.pi / n_pan)
    f2 = -np.pi / 2 + (np.arange(n_tilt) + 0.5) * (np.pi / n_tilt)
    k = np.arange(h1)[:, None] * f1[None, :]
    m = 2 * np.arange(h2)[None, :] * f2[:, None]
    w = 2.0 / np.pi**2 * (2 * np.pi / n_pan) * (np.pi / n_tilt)
    out = (w * np.cos(k), w * np.sin(k), np.cos(m), np.sin(m))  # (H1,P) (H1,P) (T,H2) (T,H2)
    for a in out:
        a.setflags(write=False)
    return out


def lambdas(h1: int, h2: int) -> np.ndarray:
    """The (H1, H2) weights of Eq. 4.3."""
    lam = np.ones((h1, h2))
    lam[0, :] = 0.5
    lam[:, 0] = 0.5
    lam[0, 0] = 0.25
    return lam


# ---------------------------------------------------------------- DSA
def deformation_map(points: np.ndarray, config: DescriptorConfig = DescriptorConfig(), up: np.ndarray | None = None) -> np.ndarray:
    """rho_o on the (n_pan, n_tilt) grid of Eq. 4.1: rho0 + the largest radius per cell, rho0 where empty."""
    p = points - points.mean(axis=0)
    q = p @ _frame(up).T
    r = np.linalg.norm(q, axis=1)
    f1 = np.arctan2(q[:, 1], q[:, 0])
    f2 = np.arcsin(np.clip(q[:, 2] / np.maximum(r, 1e-12), -1.0, 1.0))
    n_pan, n_tilt = config.grid
    i = np.clip(((f1 + np.pi) * (n_pan / (2 * np.pi))).astype(np.int64), 0, n_pan - 1)
    j = np.clip(((f2 + np.pi / 2) * (n_tilt / np.pi)).astype(np.int64), 0, n_tilt - 1)
    rmax: np.ndarray = np.zeros(n_pan * n_tilt)
    np.maximum.at(rmax, i * n_tilt + j, r)
    rmax = rmax.reshape(n_pan, n_tilt)
    if config.fill > 0:
        rmax = _fill_holes(rmax, config.fill, config.fill_min)
    return config.rho0 + rmax


def _fill_holes(rmax: np.ndarray, passes: int, need: int) -> np.ndarray:
    """Empty cells (0) with >= ``need`` occupied 8-neighbours get their mean; pan (axis 0) wraps."""
    r = rmax.copy()
    for _ in range(passes):
        occ = (r > 0).astype(np.float64)
        pr = np.pad(r, ((1, 1), (0, 0)), mode="wrap")
        po = np.pad(occ, ((1, 1), (0, 0)), mode="wrap")
        pr = np.pad(pr, ((0, 0), (1, 1)))
        po = np.pad(po, ((0, 0), (1, 1)))
        P, T = r.shape
        s = np.zeros_like(r)
        n = np.zeros_like(r)
        for di in (0, 1, 2):
            for dj in (0, 1, 2):
                if di == 1 and dj == 1:
                    continue
                s += pr[di : di + P, dj : dj + T]
                n += po[di : di + P, dj : dj + T]
        hole = (occ == 0) & (n >= need)
        if not hole.any():
            break
        r[hole] = s[hole] / n[hole]
    return r


def coefficients(rho: np.ndarray, h1: int, h2: int) -> np.ndarray:
    """The (H1, H2, 4) vectors z of Eq. 4.5 by cell-centre integration (four matrix products)."""
    cp, sp, ct, st = _bases(rho.shape[0], rho.shape[1], h1, h2)
    a, b = cp @ rho, sp @ rho  # (H1, T)
    return np.stack([a @ ct, b @ ct, a @ st, b @ st], axis=-1)


def reconstruct(z: np.ndarray, grid: tuple[int, int]) -> np.ndarray:
    """rho_o on the cell centres from z by Eq. 4.2 (with the lambdas of Eq. 4.3)."""
    h1, h2 = z.shape[:2]
    cp, sp, ct, st = _bases(grid[0], grid[1], h1, h2)
    w = 2.0 / np.pi**2 * (2 * np.pi / grid[0]) * (np.pi / grid[1])
    cp, sp = cp / w, sp / w
    zl = z * lambdas(h1, h2)[..., None]
    return cp.T @ zl[..., 0] @ ct.T + sp.T @ zl[..., 1] @ ct.T + cp.T @ zl[..., 2] @ st.T + sp.T @ zl[..., 3] @ st.T


def dsa(points: np.ndarray, config: DescriptorConfig = DescriptorConfig(), up: np.ndarray | None = None) -> np.ndarray:
    """The H1*H2 DSA vector I (Eq. 4.6) of a clean cloud."""
    z = coefficients(deformation_map(points, config, up), config.h1, config.h2)
    return np.einsum("ijk,ijk->ij", z, z).ravel()


# ---------------------------------------------------------------- D2 shape distribution
def d2(points: np.ndarray, config: DescriptorConfig = DescriptorConfig(), up: np.ndarray | None = None) -> np.ndarray:
    """Pair-distance histogram + height histogram + 4 yaw-invariant extents (all metres, size kept)."""
    q = points @ _frame(up).T
    rng = np.random.default_rng(config.seed)
    a = rng.integers(0, len(q), config.d2_pairs)
    b = rng.integers(0, len(q), config.d2_pairs)
    dist = np.linalg.norm(q[a] - q[b], axis=1)
    h_d2 = np.histogram(np.minimum(dist, config.d2_max * (1 - 1e-9)), bins=config.d2_bins, range=(0.0, config.d2_max))[0]
    z = q[:, 2] - q[:, 2].min()
    h_z = np.histogram(np.minimum(z, config.height_max * (1 - 1e-9)), bins=config.height_bins, range=(0.0, config.height_max))[0]
    xy = q[:, :2] - q[:, :2].mean(axis=0)
    ev = np.sqrt(np.maximum(np.linalg.eigvalsh(np.cov(xy.T)), 0.0))[::-1]
    extents = np.array([z.max(), ev[0], ev[1], np.sqrt((xy**2).sum(axis=1)).max()])
    return np.concatenate([h_d2 / config.d2_pairs, h_z / len(q), extents])


def run(points: np.ndarray, config: DescriptorConfig = DescriptorConfig(), up: np.ndarray | None = None) -> Descriptor:
    """Descriptor of one object's cloud; ``up`` is the vertical (world z for floor objects).

    An empty, one-point, all-NaN or degenerate cloud gives ``found=False`` with the reason.
    """
    with Stopwatch() as sw:
        p, reason = _clean(points, config)
        vec = None
        if p is not None:
            try:
                if config.method == "dsa":
                    vec = dsa(p, config, up)
                elif config.method == "d2":
                    vec = d2(p, config, up)
                else:
                    vec = np.concatenate([dsa(p, config, up), d2(p, config, up)])
            except ValueError as e:
                reason = str(e)
    if vec is None:
        return Descriptor(found=False, reason=reason, ms=sw.ms, vector=None, method=config.method)
    return Descriptor(found=True, ms=sw.ms, vector=vec, method=config.method)
