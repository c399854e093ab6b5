"""The learned pointing direction (direction method ``"learned"``) and its fusion with the geometry (``"fused"``).

The net sees the hand through a virtual camera: a pinhole at the Kinect's centre turned to look
straight at the hand-box centre (image "up" kept), with a metric field of view at the hand's depth.
Two such views, ``FINE_M`` (the fingers) and ``CONTEXT_M`` (hand, wrist and forearm) wide, each
``CROP`` pixels square, carry five channels: RGB, depth relative to the hand
(``(z - z_hand) / DEPTH_SPAN_M``, clipped) and depth validity. Because the view is turned onto the hand,
the same pointing pose gives the same crop wherever it is in the image, and mirroring or rolling the
crop is an exact mirror or roll of the 3D direction (the training augmentations). The net outputs a
direction in the view's frame and a von Mises-Fisher concentration kappa; the answer is turned back
into the camera frame.

``"fused"`` combines the net with ``"finger+"``: the product of two von Mises-Fisher densities is one
with mean ``kappa_net * mu_net + kappa_geo * mu_geo``. The geometry's kappa comes from its measured
errors per depth band (in the model's manifest entry, fitted by ``pointcog train direction``); when
the two disagree by more than ``gate_deg`` the geometry has failed (a wrong end, a hidden finger) more
often than the net, so the net's answer stands alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from pointcog.types import Intrinsics

if TYPE_CHECKING:
    from pointcog.models import OnnxSession

CROP = 64
FINE_M = 0.32
CONTEXT_M = 0.9
DEPTH_SPAN_M = 0.25
DEPTH_CLIP = 1.5
CHANNELS = 5
#: RGB normalisation, as the other shipped nets ((x / 255 - 0.45) / 0.25).
_RGB_LUT = ((np.arange(256, dtype=np.float32) / 255.0 - 0.45) / 0.25).astype(np.float32)
Box = tuple[float, float, float, float]
#: Pixels of a grid twice as fine as the crop's -> crop pixels.
_SUPERSAMPLE = np.array([[0.5, 0, -0.25], [0, 0.5, -0.25], [0, 0, 1.0]])


@dataclass(frozen=True)
class HandView:
    """A virtual camera on the hand: ``R`` turns camera-frame vectors into the view's frame."""

    R: np.ndarray
    z_hand: float
    centre: tuple[float, float]


def view_rotation(intrinsics: Intrinsics, u: float, v: float) -> np.ndarray:
    """Rotation (rows x', y', z') whose z' is the camera ray through pixel (u, v) and whose x' is level
    (perpendicular to the camera's y axis), so the view keeps the image's "up"."""
    z = np.array([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1.0])
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def hand_view(intrinsics: Intrinsics, box: Box, z_hand: float, shift: tuple[float, float] = (0.0, 0.0)) -> HandView:
    """The view centred on the box centre (moved by ``shift`` box sizes: the training's box jitter)."""
    x0, y0, x1, y1 = (float(b) for b in box)
    u = (x0 + x1) / 2 + shift[0] * (x1 - x0)
    v = (y0 + y1) / 2 + shift[1] * (y1 - y0)
    return HandView(view_rotation(intrinsics, u, v), float(z_hand), (u, v))


def _view_homography(intrinsics: Intrinsics, view: HandView, side_m: float, roll: float = 0.0) -> tuple[np.ndarray, float]:
    """Homography from crop pixels to image pixels, and the view's focal length (pixels)."""
    f = CROP * view.z_hand / side_m
    c = (CROP - 1) / 2.0
    kv_inv = np.array([[1 / f, 0, -c / f], [0, 1 / f, -c / f], [0, 0, 1.0]])
    cr, sr = math.cos(roll), math.sin(roll)
    roll_m = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1.0]])  # crop rays -> view rays
    k = np.array([[intrinsics.fx, 0, intrinsics.cx], [0, intrinsics.fy, intrinsics.cy], [0, 0, 1.0]])
    return k @ view.R.T @ roll_m @ kv_inv, f


def view_crop(
    rgb: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, view: HandView, side_m: float, roll: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The view's (CROP, CROP, 3) uint8 colour and (CROP, CROP) float32 depth along the view's axis (m, 0 = none)."""
    h, f = _view_homography(intrinsics, view, side_m, roll)
    flags = cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR
    if intrinsics.fx / f > 2.0:
        # shrinking: sample at twice the crop's resolution and average 2x2 blocks, so that a thin finger
        # is averaged into the crop rather than dropped between samples (the same at training and run time)
        fine = cv2.warpPerspective(rgb, h @ _SUPERSAMPLE, (2 * CROP, 2 * CROP), flags=flags, borderMode=cv2.BORDER_CONSTANT)
        colour = cv2.resize(fine, (CROP, CROP), interpolation=cv2.INTER_AREA)
    else:
        colour = cv2.warpPerspective(rgb, h, (CROP, CROP), flags=flags, borderMode=cv2.BORDER_CONSTANT)
    z = cv2.warpPerspective(
        depth.astype(np.float32, copy=False),
        h,
        (CROP, CROP),
        flags=cv2.WARP_INVERSE_MAP | cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT,
    )
    # depth along the view's axis: a crop pixel's camera ray r (z component 1 on the image) has view z 1 / r_z
    g = np.arange(CROP, dtype=np.float64)
    c = (CROP - 1) / 2.0
    cr, sr = math.cos(roll), math.sin(roll)
    xv, yv = (g[None, :] - c) / f, (g[:, None] - c) / f
    ray_z = view.R[0, 2] * (cr * xv - sr * yv) + view.R[1, 2] * (sr * xv + cr * yv) + view.R[2, 2]
    return colour, (z / ray_z).astype(np.float32)


def crop_channels(colour: np.ndarray, z: np.ndarray, z_hand: float) -> np.ndarray:
    """(5, CROP, CROP) float32 net input of one view: normalised RGB, relative depth, validity."""
    out = np.empty((CHANNELS, CROP, CROP), np.float32)
    for ch in range(3):
        out[ch] = _RGB_LUT[colour[:, :, ch]]
    valid = z > 0
    out[3] = np.where(valid, np.clip((z - z_hand) / DEPTH_SPAN_M, -DEPTH_CLIP, DEPTH_CLIP), 0.0)
    out[4] = valid
    return out


def net_input(rgb: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, view: HandView, roll: float = 0.0) -> np.ndarray:
    """(2 * CHANNELS, CROP, CROP): the fine view's channels, then the context view's."""
    parts = [crop_channels(*view_crop(rgb, depth, intrinsics, view, side, roll), view.z_hand) for side in (FINE_M, CONTEXT_M)]
    return np.concatenate(parts, axis=0)


def to_camera(view: HandView, d_view: np.ndarray) -> np.ndarray:
    d = view.R.T @ np.asarray(d_view, np.float64)
    return d / np.linalg.norm(d)


def to_view(view: HandView, d_camera: np.ndarray) -> np.ndarray:
    return view.R @ np.asarray(d_camera, np.float64)


def unit_and_kappa(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Net output (n, 4) -> unit directions (n, 3) and concentrations (n,) (kappa = exp(raw[3]) in [1, e^10])."""
    raw = np.asarray(raw, np.float64).reshape(-1, 4)
    d = raw[:, :3] / np.maximum(np.linalg.norm(raw[:, :3], axis=1, keepdims=True), 1e-12)
    return d, np.exp(np.clip(raw[:, 3], 0.0, 10.0))


def band_kappa(table: dict[str, Any], z: float) -> float:
    """A per-depth-band concentration from a manifest table {"edges_m": [a, b], "kappa": [k0, k1, k2]}."""
    edges = [float(e) for e in table["edges_m"]]
    return float(table["kappa"][int(np.searchsorted(edges, z))])


def fuse(mu_net: np.ndarray, kappa_net: float, mu_geo: np.ndarray | None, kappa_geo: float, gate_deg: float) -> np.ndarray:
    """Product of the two von Mises-Fisher densities (module docstring); the net alone past the gate."""
    if mu_geo is None:
        return mu_net
    if float(np.clip(mu_net @ mu_geo, -1, 1)) < math.cos(math.radians(gate_deg)):
        return mu_net
    m = kappa_net * mu_net + kappa_geo * mu_geo
    return m / np.linalg.norm(m)


class DirectionNet:
    """The ONNX direction net with its session and calibration; ``DirectionNet.load()`` reads the shipped one."""

    def __init__(self, session: OnnxSession, calibration: dict[str, Any] | None = None) -> None:
        self.session = session
        self.calibration = dict(calibration or {})
        self._in = session.get_inputs()[0].name

    @classmethod
    def load(cls, models_dir: str | Path | None = None, threads: int = 1) -> DirectionNet:
        from pointcog import models

        entry = models.load_manifest(models_dir)["models"].get("direction", {})
        return cls(models.session("direction", models_dir, threads=threads), entry.get("calibration"))

    def predict(self, rgb: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, box: Box, z_hand: float) -> tuple[np.ndarray, float]:
        """Unit pointing direction (camera frame) and its concentration kappa for one hand."""
        view = hand_view(intrinsics, box, z_hand)
        x = net_input(rgb, depth, intrinsics, view)[None]
        d, kappa = unit_and_kappa(self.session.run(None, {self._in: x})[0])
        return to_camera(view, d[0]), float(kappa[0]) * float(self.calibration.get("kappa_scale", 1.0))

    def geometry_kappa(self, z: float) -> float:
        table = self.calibration.get("geometry_kappa")
        return band_kappa(table, z) if table else 0.0


_LOADED: dict[str, DirectionNet] = {}


def shared(models_dir: str | Path | None = None) -> DirectionNet:
    """One DirectionNet per models folder, loaded on first use (raises ModelError when it is missing)."""
    from pointcog.models import models_dir as resolve

    key = str(resolve(models_dir))
    if key not in _LOADED:
        _LOADED[key] = DirectionNet.load(models_dir)
    return _LOADED[key]


__all__ = [
    "CHANNELS",
    "CONTEXT_M",
    "CROP",
    "DirectionNet",
    "FINE_M",
    "HandView",
    "band_kappa",
    "crop_channels",
    "fuse",
    "hand_view",
    "net_input",
    "shared",
    "to_camera",
    "to_view",
    "unit_and_kappa",
    "view_crop",
    "view_rotation",
]
