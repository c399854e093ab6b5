"""Kinect v1 sensor model: what the sensor returns for a clean rendered frame.

The renderer gives exact metric depth (z along the optical axis, 0 = no surface)
and clean colour. :func:`apply_depth_model` turns that depth into Kinect v1
depth in this order, every step vectorised over the whole image:

1. sanitise: NaN, inf and non-positive depths are "no reading" (0);
2. projector shadows (:func:`projector_shadow_mask`): surfaces the IR
   projector, ``baseline`` to the camera's +x, cannot light read 0;
3. lateral noise (Nguyen, Izadi, Lovell 2012, "Modeling Kinect Sensor Noise
   for Improved 3D Reconstruction and Tracking", 3DIMPVT): each pixel samples
   the depth at a position displaced by a rounded Gaussian offset whose sigma
   grows with the angle between the surface normal and the camera ray, so
   silhouettes and shadow borders turn jagged as on a real Kinect;
4. axial noise plus disparity quantisation (see :func:`apply_depth_model`);
5. range cut: readings outside [min_range, max_range] are 0;
6. optionally the thesis's 8-bit JPEG storage of depth.

The colour camera (:func:`apply_color_model`) optionally has its own look, off in the
shipped profiles but "kinect-look" (and settable per scene): a slight optical blur,
vignetting, white balance and exposure (per-channel gains in linear light through one
lookup table), then the sensor noise.

Gaussian draws use inverse-CDF sampling: 16-bit uniform integers from the given
generator index a table of the 65536 equiprobable N(0, 1) quantiles (rescaled to
unit variance, tails cut at 4.3 sigma). That is about ten times faster than
``Generator.standard_normal`` and is indistinguishable from it at sensor-noise
accuracy. All randomness comes from the caller's generator in a fixed order
(lateral u, lateral v, axial; colour in :func:`apply_color_model`), so one seed
gives byte-identical frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import ArrayLike
from scipy.special import ndtri

from pointcog.types import Intrinsics

__all__ = [
    "SensorProfile",
    "PROFILES",
    "get_profile",
    "axial_sigma",
    "lateral_sigma_px",
    "projector_shadow_mask",
    "apply_depth_model",
    "apply_color_model",
    "apply_color_look",
    "LATERAL_THETA_MAX",
    "SHADOW_TOLERANCE_PX",
    "JPEG_QUALITY",
]

#: Normal-to-ray angles are clipped here before :func:`lateral_sigma_px`
#: (87 deg -> sigma 1.8 px): Nguyen's fit diverges at pi/2, and silhouettes and
#: holes, where the estimated normal is perpendicular to the ray, get this value.
LATERAL_THETA_MAX = math.radians(87.0)
#: A pixel is shadowed when an occluder to its right maps to a projector column
#: less than half a pixel to the right of its own: the occluder's pixel covers
#: +-0.5 px, so its true edge lies on average half a pixel left of its centre.
SHADOW_TOLERANCE_PX = 0.5
#: Quality of the thesis-style 8-bit JPEG depth storage.
JPEG_QUALITY = 90


@dataclass(frozen=True)
class SensorProfile:
    """Parameters of the depth/colour sensor model (lengths in metres, disparity in px)."""

    name: str
    min_range: float = 0.5
    max_range: float = 4.5
    baseline: float = 0.075  # projector at +x of the camera, optical frame
    shadows: bool = True
    subpixel: float = 1 / 8  # disparity quantisation step (px); 0 = none
    axial_noise: bool = True
    lateral_noise: bool = True
    eight_bit: bool = False  # depth stored through 8 bits as a JPEG (the thesis's recordings)
    rgb_noise_sigma: float = 2.0  # 8-bit levels
    # The colour camera's look (the defaults change nothing): per-channel gains in linear light (the
    # white balance's error), exposure in stops, Gaussian blur sigma in px, vignetting (the share of
    # light lost in the image corners, falling off as r^2).
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    exposure_ev: float = 0.0
    blur_sigma: float = 0.0
    vignette: float = 0.0

    def __post_init__(self) -> None:
        if not (self.min_range >= 0 and self.max_range > self.min_range):
            raise ValueError(f"SensorProfile {self.name!r}: need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if not (math.isfinite(self.baseline) and self.baseline > 0):
            raise ValueError(f"SensorProfile {self.name!r}: baseline must be positive and finite, got {self.baseline}")
        if not (math.isfinite(self.subpixel) and self.subpixel >= 0):
            raise ValueError(f"SensorProfile {self.name!r}: subpixel must be >= 0, got {self.subpixel}")
        if not (math.isfinite(self.rgb_noise_sigma) and self.rgb_noise_sigma >= 0):
            raise ValueError(f"SensorProfile {self.name!r}: rgb_noise_sigma must be >= 0, got {self.rgb_noise_sigma}")
        wb = tuple(float(g) for g in self.white_balance)
        if len(wb) != 3 or not all(math.isfinite(g) and 0 < g <= 8 for g in wb):
            raise ValueError(f"SensorProfile {self.name!r}: white_balance must be 3 gains in (0, 8], got {self.white_balance!r}")
        object.__setattr__(self, "white_balance", wb)
        if not (math.isfinite(self.exposure_ev) and -4 <= self.exposure_ev <= 4):
            raise ValueError(f"SensorProfile {self.name!r}: exposure_ev must be in [-4, 4], got {self.exposure_ev}")
        if not (math.isfinite(self.blur_sigma) and 0 <= self.blur_sigma <= 5):
            raise ValueError(f"SensorProfile {self.name!r}: blur_sigma must be in [0, 5] px, got {self.blur_sigma}")
        if not (math.isfinite(self.vignette) and 0 <= self.vignette < 1):
            raise ValueError(f"SensorProfile {self.name!r}: vignette must be in [0, 1), got {self.vignette}")
        if self.eight_bit and not math.isfinite(self.max_range):
            raise ValueError(f"SensorProfile {self.name!r}: eight_bit needs a finite max_range to scale by")


PROFILES: dict[str, SensorProfile] = {
    # Exact depth and colour: no noise, shadows, quantisation or range cut (0 stays 0).
    "clean": SensorProfile(
        "clean",
        min_range=0.0,
        max_range=math.inf,
        shadows=False,
        subpixel=0.0,
        axial_noise=False,
        lateral_noise=False,
        rgb_noise_sigma=0.0,
    ),
    "kinect": SensorProfile("kinect"),
    "kinect-8bit": SensorProfile("kinect-8bit", eight_bit=True),
    # The Kinect v1 colour camera's own look: its Bayer-demosaiced 640x480 is soft, a little dark in
    # the corners, warm under indoor light with its auto white balance, and noisier than "kinect".
    "kinect-look": SensorProfile(
        "kinect-look", rgb_noise_sigma=3.0, white_balance=(1.06, 1.0, 0.9), exposure_ev=0.0, blur_sigma=0.7, vignette=0.25
    ),
}


def get_profile(name: str) -> SensorProfile:
    """The profile called ``name``; ValueError naming it and the known ones otherwise."""
    try:
        return PROFILES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown sensor profile {name!r}; known profiles: {sorted(PROFILES)}") from None


def axial_sigma(z: np.ndarray) -> np.ndarray:
    """Kinect v1 axial (depth) noise std in metres at depth z (Nguyen et al. 2012, eq. 7)."""
    z = np.asarray(z, dtype=np.float32)
    d = z - np.float32(0.4)
    return np.float32(0.0012) + np.float32(0.0019) * d * d


def lateral_sigma_px(theta: ArrayLike) -> np.ndarray:
    """Kinect v1 lateral noise std in pixels at normal-to-ray angle theta (rad) (Nguyen et al. 2012).

    theta is clipped to [0, LATERAL_THETA_MAX] since the fit diverges at pi/2.
    """
    t = np.clip(np.asarray(theta, dtype=np.float32), 0.0, np.float32(LATERAL_THETA_MAX))
    return np.float32(0.8) + np.float32(0.035) * t / (np.float32(math.pi / 2) - t)


@lru_cache(maxsize=8)
def _grids(intrinsics: Intrinsics, h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel constants, float32: u and u - cx (1,W); v - cy (H,1); |ray|^2 (H,W)."""
    u = np.arange(w, dtype=np.float32)[None, :]
    du = u - np.float32(intrinsics.cx)
    dv = np.arange(h, dtype=np.float32)[:, None] - np.float32(intrinsics.cy)
    r2 = (du / np.float32(intrinsics.fx)) ** 2 + (dv / np.float32(intrinsics.fy)) ** 2 + np.float32(1.0)
    for a in (u, du, dv, r2):
        a.setflags(write=False)
    return u, du, dv, r2


@lru_cache(maxsize=1)
def _normal_table() -> np.ndarray:
    """The 65536 equiprobable N(0,1) quantiles, float32, rescaled to unit variance."""
    q = ndtri((np.arange(65536, dtype=np.float64) + 0.5) / 65536.0)
    q /= np.sqrt(np.mean(q * q))
    q = q.astype(np.float32)
    q.setflags(write=False)
    return q


@lru_cache(maxsize=1)
def _normal_table_8bit() -> np.ndarray:
    """The 256 equiprobable N(0,1) quantiles, float32 (1,256) for cv2.LUT, unit variance."""
    q = ndtri((np.arange(256, dtype=np.float64) + 0.5) / 256.0)
    q /= np.sqrt(np.mean(q * q))
    q = q.astype(np.float32).reshape(1, 256)
    q.setflags(write=False)
    return q


def _normals(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Standard normal float32 draws by 16-bit inverse-CDF lookup (see module docstring)."""
    n = int(np.prod(shape))
    idx = np.frombuffer(rng.bytes(2 * n), dtype=np.uint16)
    return _normal_table().take(idx).reshape(shape)


@lru_cache(maxsize=8)
def _rounded_noise_luts(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """uint8 LUTs (positive part, negative part) of round(sigma * N) over 8-bit uniforms."""
    k = np.rint(_normal_table_8bit().astype(np.float64) * sigma)
    k = np.clip(k, -255, 255)
    pos, neg = np.maximum(k, 0).astype(np.uint8), np.maximum(-k, 0).astype(np.uint8)
    for a in (pos, neg):
        a.setflags(write=False)
    return pos, neg


def _sanitise(depth: np.ndarray) -> np.ndarray:
    """float32 copy with NaN, inf and non-positive depths set to 0 (no reading)."""
    z = np.array(depth, dtype=np.float32, copy=True)
    if z.ndim != 2:
        raise ValueError(f"depth must be an (H,W) image, got shape {z.shape}")
    z[~((z > 0) & (z < np.inf))] = 0.0
    return z


def _check_size(z: np.ndarray, intrinsics: Intrinsics) -> None:
    if z.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(f"depth is {z.shape[1]}x{z.shape[0]}, intrinsics are for {intrinsics.width}x{intrinsics.height}")


def _shadow_mask(z: np.ndarray, intrinsics: Intrinsics, baseline: float) -> np.ndarray:
    h, w = z.shape
    valid = z > 0
    if w < 2 or not valid.any():
        return np.zeros_like(valid)
    fb = np.float32(intrinsics.fx * baseline)
    u = _grids(intrinsics, h, w)[0]
    with np.errstate(divide="ignore"):
        up = np.where(valid, u - fb / z, np.float32(np.inf))  # projector column; no surface never occludes
    # An occluder lies at most f b / z_min (+ tolerance) columns right of what it shadows.
    reach = float(np.max(u - up)) + SHADOW_TOLERANCE_PX + 1.0
    span = 1
    while span < min(reach, w):
        span *= 2
    # m[:, i] = min(up[:, i+1 : i+1+span]) by doubling windows on flat rows padded
    # with span columns of inf (contiguous 1-D minimum is several times faster).
    src = np.full((h, w + span), np.inf, dtype=np.float32)
    src[:, : w - 1] = up[:, 1:]
    src, dst = src.ravel(), np.empty(src.size, dtype=np.float32)
    s = 1
    while s < span:
        np.minimum(src[:-s], src[s:], out=dst[:-s])
        dst[-s:] = src[-s:]
        src, dst = dst, src
        s *= 2
    m = src.reshape(h, w + span)[:, :w]
    return valid & (m < up + np.float32(SHADOW_TOLERANCE_PX))


def projector_shadow_mask(depth: np.ndarray, intrinsics: Intrinsics, baseline: float) -> np.ndarray:
    """Pixels (True) whose surface the IR projector, at x = +baseline, cannot see.

    Epipolar lines are image rows: the pixel (u, v) at depth z meets projector
    column u_p = u - f b / z. It is in shadow when some surface to its right on
    the row maps to u_p' < u_p + SHADOW_TOLERANCE_PX (a reverse running minimum).
    A slab at z_n before a wall at z_f shadows f b (1/z_n - 1/z_f) px of wall on
    its left. Pixels with no surface (0, NaN) neither occlude nor are shadowed.
    """
    z = _sanitise(depth)
    _check_size(z, intrinsics)
    if not baseline > 0:
        raise ValueError(f"baseline must be positive (projector at +x), got {baseline}")
    return _shadow_mask(z, intrinsics, baseline)


def _lateral_sigma_image(z: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Per-pixel lateral sigma (px) from normals of the clean depth's back-projected points.

    With P = z * (a, b, 1), a = (u-cx)/fx, b = (v-cy)/fy, the cross product of
    dP/du and dP/dv is parallel to n = (-fx z_u, -fy z_v, (u-cx) z_u + (v-cy) z_v + z),
    and n . (a, b, 1) = z, so cos(theta) = z / (|n| |ray|) (central differences).
    Depth jumps and holes give huge gradients, theta -> pi/2, the largest sigma.
    sigma(theta) is looked up from cos(theta) in 256 levels (0.2 deg steps at
    grazing angles, where sigma changes fast).
    """
    h, w = z.shape
    _, du, dv, _ = _grids(intrinsics, h, w)
    gu = np.zeros_like(z)  # twice the central-difference gradients (one-sided at borders)
    gv = np.zeros_like(z)
    if w > 1:
        np.subtract(z[:, 2:], z[:, :-2], out=gu[:, 1:-1])
        gu[:, 0] = z[:, 1] - z[:, 0]
        gu[:, -1] = z[:, -1] - z[:, -2]
        gu[:, 0] *= 2
        gu[:, -1] *= 2
    if h > 1:
        np.subtract(z[2:], z[:-2], out=gv[1:-1])
        gv[0] = z[1] - z[0]
        gv[-1] = z[-1] - z[-2]
        gv[0] *= 2
        gv[-1] *= 2
    nz = np.multiply(du, gu)
    nz += dv * gv
    nz += z
    nz += z
    gu *= np.float32(intrinsics.fx)
    gv *= np.float32(intrinsics.fy)
    norm: np.ndarray = cv2.magnitude(cv2.magnitude(gu, gv), nz)
    norm *= _half_ray_norm(intrinsics, h, w)  # |n| |ray| / 2
    norm += np.float32(1e-30)
    cos = np.divide(z, norm, out=norm)
    return cv2.LUT(cv2.convertScaleAbs(cos, alpha=255.0), _sigma_of_cos_table())


@lru_cache(maxsize=8)
def _half_ray_norm(intrinsics: Intrinsics, h: int, w: int) -> np.ndarray:
    """|ray| / 2 per pixel, float32."""
    r = np.sqrt(_grids(intrinsics, h, w)[3]) * np.float32(0.5)
    r.setflags(write=False)
    return r


@lru_cache(maxsize=1)
def _sigma_of_cos_table() -> np.ndarray:
    """(1,256) float32: lateral sigma at cos(theta) = k / 255."""
    theta = np.arccos(np.arange(256, dtype=np.float64) / 255.0)
    t = lateral_sigma_px(theta).astype(np.float32).reshape(1, 256)
    t.setflags(write=False)
    return t


def _gather_lateral(z: np.ndarray, intrinsics: Intrinsics, rng: np.random.Generator) -> np.ndarray:
    """Each pixel takes the depth at its position displaced by round(sigma_L * N) in u and v.

    The offsets, rounded to whole pixels anyway, use 8-bit inverse-CDF normals;
    the depth is edge-padded so the displaced positions need no clipping.
    """
    h, w = z.shape
    sigma = _lateral_sigma_image(z, intrinsics)
    n8 = _normal_table_8bit()
    pad = int(np.rint(np.float32(lateral_sigma_px(np.float32(LATERAL_THETA_MAX))) * np.abs(n8).max())) + 1
    wp = w + 2 * pad
    nu: np.ndarray = cv2.LUT(np.frombuffer(rng.bytes(z.size), dtype=np.uint8).reshape(h, w), n8)
    nv: np.ndarray = cv2.LUT(np.frombuffer(rng.bytes(z.size), dtype=np.uint8).reshape(h, w), n8)
    nu *= sigma
    np.rint(nu, out=nu)
    nv *= sigma
    np.rint(nv, out=nv)
    nv *= np.float32(wp)
    nu += nv  # flat offset, exact in float32 (|offset| < 2**24)
    idx = nu.astype(np.int32)
    idx += _padded_index(h, w, pad)
    padded = cv2.copyMakeBorder(z, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    return padded.ravel().take(idx)


@lru_cache(maxsize=8)
def _padded_index(h: int, w: int, pad: int) -> np.ndarray:
    """Flat index of each pixel in the image edge-padded by ``pad`` on every side."""
    wp = w + 2 * pad
    idx = (np.arange(h, dtype=np.int32)[:, None] + pad) * wp + (np.arange(w, dtype=np.int32)[None, :] + pad)
    idx.setflags(write=False)
    return idx


def _store_8bit_jpeg(z: np.ndarray, max_range: float) -> np.ndarray:
    """Depth through uint8 round(z / max_range * 255) and a quality-90 JPEG, back to metres."""
    scale = np.float32(255.0 / max_range)
    v = np.clip(np.rint(z * scale), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", v, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise RuntimeError("JPEG encoding of the 8-bit depth failed")
    dec = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    if dec is None:
        raise RuntimeError("JPEG decoding of the 8-bit depth failed")
    dec = dec.reshape(z.shape)
    out = dec.astype(np.float32) * np.float32(max_range / 255.0)
    out[(dec < 1) | (z <= 0)] = 0.0
    return out


def apply_depth_model(depth: np.ndarray, intrinsics: Intrinsics, profile: SensorProfile, rng: np.random.Generator) -> np.ndarray:
    """Kinect v1 depth (float32 metres, 0 = no reading) for a clean depth image.

    Axial noise: Nguyen's sigma_z(z) was measured on real Kinect output, so it
    already includes disparity quantisation. It is treated as the total: the
    Gaussian added to depth has sigma_g = sqrt(max(sigma_z^2 - q^2 / 12, 0)),
    q = z^2 * subpixel / (f b) being the depth step of one disparity level at z
    (a uniform rounding error has variance q^2/12), and the noisy depth is then
    quantised in disparity d = f b / z to multiples of ``subpixel`` px, so the
    output's std is sigma_z. The lateral noise gathers from the clean depth with
    shadowed pixels already 0, so shadow borders turn jagged too; the range cut
    is applied last, to the measured values. ``eight_bit``: the result is stored
    as uint8 round(z / max_range * 255), JPEG-encoded at quality 90 and decoded
    (deterministic), as a careless save would; pixels that were 0, or decode
    below 1, are 0.
    """
    z = _sanitise(depth)
    _check_size(z, intrinsics)
    if profile.shadows:
        z[_shadow_mask(z, intrinsics, profile.baseline)] = 0.0
    if profile.lateral_noise:
        z = _gather_lateral(z, intrinsics, rng)
    valid = z > 0
    fb = np.float32(intrinsics.fx * profile.baseline)
    s = np.float32(profile.subpixel)
    if profile.axial_noise:
        sig = axial_sigma(z)
        if s > 0:  # sigma_g^2 = sigma_z^2 - q^2 / 12, q = z^2 s / (f b)
            sig *= sig
            q2 = np.multiply(z, z)
            q2 *= q2
            q2 *= np.float32((s / fb) ** 2 / 12.0)
            sig -= q2
            np.maximum(sig, np.float32(0.0), out=sig)
            np.sqrt(sig, out=sig)
        sig *= _normals(rng, z.shape)
        sig += z
        z = sig
    if s > 0:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            dq = np.rint(np.float32(fb / s) / z)
            dq *= s
            z = np.divide(fb, dq, out=dq)
    z[~(valid & (z >= np.float32(profile.min_range)) & (z <= np.float32(profile.max_range)))] = 0.0
    if profile.eight_bit:
        z = _store_8bit_jpeg(z, profile.max_range)
    return z


def apply_color_model(rgb: np.ndarray, profile: SensorProfile, rng: np.random.Generator) -> np.ndarray:
    """Colour with Gaussian noise of ``rgb_noise_sigma`` levels, rounded and clipped, uint8.

    round(rgb + sigma N) = rgb + round(sigma N) for integer rgb, so integer offsets
    are looked up from 8-bit uniforms (256 equiprobable quantiles; colour noise
    needs no finer tails) and applied with saturating adds, which is the clip.
    A zero sigma (the clean profile) returns an unchanged copy and draws nothing.
    The profile's look (:func:`apply_color_look`) comes first; it draws nothing.
    """
    rgb = np.ascontiguousarray(rgb)
    if rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be uint8, got {rgb.dtype}")
    rgb = apply_color_look(rgb, profile)
    if profile.rgb_noise_sigma == 0:
        return rgb.copy()
    pos, neg = _rounded_noise_luts(float(profile.rgb_noise_sigma))
    u8 = np.frombuffer(rng.bytes(rgb.size), dtype=np.uint8).reshape(rgb.shape)
    out = cv2.add(rgb, cv2.LUT(u8, pos))
    return cv2.subtract(out, cv2.LUT(u8, neg))


def has_color_look(profile: SensorProfile) -> bool:
    """Whether the profile's colour look changes anything."""
    return profile.white_balance != (1.0, 1.0, 1.0) or profile.exposure_ev != 0 or profile.blur_sigma > 0 or profile.vignette > 0


@lru_cache(maxsize=32)
def _gain_lut(gains: tuple[float, float, float], exposure_ev: float) -> np.ndarray:
    """(1, 256, 3) uint8 LUT: sRGB level -> linear, times the channel's gain and 2^ev, back to sRGB."""
    x = (np.arange(256, dtype=np.float64) / 255.0) ** 2.2
    g = np.asarray(gains, dtype=np.float64) * 2.0**exposure_ev
    out = np.rint(255.0 * np.clip(x[:, None] * g[None, :], 0.0, 1.0) ** (1 / 2.2))
    lut = out.astype(np.uint8).reshape(1, 256, 3)
    lut.setflags(write=False)
    return lut


@lru_cache(maxsize=8)
def _vignette_map(h: int, w: int, strength: float) -> np.ndarray:
    """(H, W, 3) uint8 gains (255 = 1): 1 - strength * (r / r_corner)^2.

    Worked out on the top-left quadrant and mirrored (a scene draws its own strength, so the map is made
    once a scene): the offsets from the centre are exact half-integers, so mirrored texels get the very
    same floats, and the map is that of the whole-frame arithmetic, a quarter of the work."""
    hh, hw = (h + 1) // 2, (w + 1) // 2
    v = (np.arange(hh, dtype=np.float64) - (h - 1) / 2.0)[:, None]
    u = (np.arange(hw, dtype=np.float64) - (w - 1) / 2.0)[None, :]
    r2 = (u * u + v * v) / ((w - 1) ** 2 / 4.0 + (h - 1) ** 2 / 4.0)
    quadrant = np.rint(255.0 * (1.0 - strength * r2)).astype(np.uint8)
    m = np.empty((h, w, 3), np.uint8)
    m[:hh, :hw] = quadrant[:, :, None]
    m[:hh, w - hw :] = quadrant[:, ::-1, None]
    m[h - hh :] = m[:hh][::-1]
    m.setflags(write=False)
    return m


def apply_color_look(rgb: np.ndarray, profile: SensorProfile) -> np.ndarray:
    """The colour camera's look on a clean uint8 image: blur (the optics and demosaicing), vignetting,
    then white balance and exposure (one per-channel table); the input itself where the profile has no
    look. Deterministic (OpenCV's fixed-point paths), no random draws."""
    if not has_color_look(profile):
        return rgb
    out = rgb
    if profile.blur_sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), float(profile.blur_sigma))
    if profile.vignette > 0:
        out = cv2.multiply(out, _vignette_map(out.shape[0], out.shape[1], float(profile.vignette)), scale=1.0 / 255.0)
    if profile.white_balance != (1.0, 1.0, 1.0) or profile.exposure_ev != 0:
        out = cv2.LUT(out, _gain_lut(profile.white_balance, float(profile.exposure_ev)))
    return np.ascontiguousarray(out)
