"""Shared training helpers: a light frame loader (RGB + boxes only), seeded augmentation, CenterNet targets."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pointcog.console import progress_bar
from pointcog.data import DATASET_FILE, check_header, frame_path, read_json, read_png


@dataclass
class Frames:
    rgb: list[np.ndarray]
    hand: list[tuple[float, float, float, float] | None]
    human: list[tuple[float, float, float, float] | None]
    pointing: list[bool]
    gesture: list[str]
    band: list[str | None]
    split: list[str]
    index: list[int]
    #: (H,W) bool masks of the person's skin (see :func:`skin_pixels`), when loaded with ``masks=True``
    hand_mask: list[np.ndarray] = field(default_factory=list)
    #: the bystanders' visible person boxes of each frame (other people, who do not gesture; empty in one-person sets)
    others: list[list[tuple[float, float, float, float]]] = field(default_factory=list)


HAND_IDS = (5, 6)  # the gesturing and the other hand in the instance masks (sim.world.simulation.INSTANCE_IDS)
PERSON_ID = 4


def skin_pixels(rgb: np.ndarray, ids: np.ndarray, chroma_tol: float = 0.035) -> np.ndarray:
    """The person's skin: both hands (instance ids 5, 6) and the person's pixels (id 4: body, arms, face) whose
    chromaticity (r, g, b) / (r + g + b) lies within ``chroma_tol`` of the hands' median (bare arms, face)."""
    hands = np.isin(ids, HAND_IDS)
    if not hands.any():
        return hands
    px = rgb[hands].astype(np.float32) + 1.0
    ref = np.median(px / px.sum(axis=1, keepdims=True), axis=0)
    body = ids == PERSON_ID
    q = rgb[body].astype(np.float32) + 1.0
    near = np.abs(q / q.sum(axis=1, keepdims=True) - ref).max(axis=1) < chroma_tol
    out = hands.copy()
    out[body] = near
    return out


def load_frames(root: str | Path, splits: tuple[str, ...] | None = None, limit: int = 0, masks: bool = False) -> Frames:
    """RGB images and truth boxes of a dataset folder (no depth; the skin masks only with ``masks``)."""
    if "," in str(root):  # several folders, joined in order
        parts = [load_frames(r, splits, limit, masks) for r in str(root).split(",") if r]
        out = Frames([], [], [], [], [], [], [], [])
        for p in parts:
            for k in out.__dataclass_fields__:
                getattr(out, k).extend(getattr(p, k))
        return out
    root = Path(root)
    if (root / DATASET_FILE).exists():
        meta = read_json(root / DATASET_FILE)
        check_header(meta, root / DATASET_FILE)
        index = meta["frames"]
    else:  # an unfinished run: the frames its finished shards hold (every frame file is written per shard)
        index = []
        for truth in sorted((root / "truth").glob("*.json")):
            if (root / "rgb" / (truth.stem + ".png")).exists():
                index.append({"index": int(truth.stem), "split": read_json(truth)["dataset"]["split"]})
    out = Frames([], [], [], [], [], [], [], [])
    for f in progress_bar(index, desc=f"loading {root}", unit="frame", leave=False):
        if splits is not None and f["split"] not in splits:
            continue
        t = read_json(root / frame_path("truth", f["index"]))
        out.rgb.append(read_png(root / frame_path("rgb", f["index"]), 3, np.uint8))
        out.hand.append(None if t["hand_box"] is None else tuple(t["hand_box"]))
        out.human.append(None if t["human_box"] is None else tuple(t["human_box"]))
        out.others.append([tuple(b["human_box"]) for b in t.get("bystanders", ()) if b["human_box"] is not None])
        out.pointing.append(bool(t["is_pointing"]))
        out.gesture.append(t["gesture"])
        out.band.append(t["band"])
        out.split.append(f["split"])
        out.index.append(int(f["index"]))
        if masks:
            ids = read_png(root / frame_path("mask", f["index"]), 1, np.uint16)
            out.hand_mask.append(skin_pixels(out.rgb[-1], ids))
        if limit and len(out.rgb) >= limit:
            break
    return out


def hue_rotation(deg: float) -> np.ndarray:
    """3x3 matrix rotating RGB colours by ``deg`` about the grey axis (a hue shift that keeps the grey level)."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    k = 1.0 / 3.0
    r3 = math.sqrt(k)
    return np.array(
        [
            [c + (1 - c) * k, k * (1 - c) - r3 * s, k * (1 - c) + r3 * s],
            [k * (1 - c) + r3 * s, c + k * (1 - c), k * (1 - c) - r3 * s],
            [k * (1 - c) - r3 * s, k * (1 - c) + r3 * s, c + k * (1 - c)],
        ],
        np.float32,
    )


def colour_jitter(
    img: np.ndarray, rng: np.random.Generator, strength: float = 1.0, sat_max: float | None = None, hue_deg: float = 0.0
) -> np.ndarray:
    """Heavy photometric jitter on a uint8 RGB image: gain, contrast, per-channel gain, saturation, gamma, blur, noise.

    ``sat_max`` replaces the top of the saturation factor's range (1 + 0.5 strength); ``hue_deg`` > 0 adds a hue
    rotation of up to that many degrees either way (both off: the original jitter, draw for draw)."""
    x: np.ndarray = img.astype(np.float32) / 255.0
    if rng.uniform() < 0.2:
        k = int(rng.choice([3, 5]))
        x = cv2.GaussianBlur(x, (k, k), 0)
    gray = x.mean(axis=2, keepdims=True)
    sat = rng.uniform(1 - 0.7 * strength, 1 + 0.5 * strength if sat_max is None else sat_max) if rng.uniform() > 0.05 else 0.0
    x = gray + (x - gray) * sat
    if hue_deg > 0:
        x = x @ hue_rotation(float(rng.uniform(-hue_deg, hue_deg))).T
    x = x * rng.uniform(1 - 0.25 * strength, 1 + 0.25 * strength, size=3).astype(np.float32)
    m = x.mean()
    x = (x - m) * rng.uniform(1 - 0.4 * strength, 1 + 0.4 * strength) + m
    x = x * rng.uniform(1 - 0.5 * strength, 1 + 0.6 * strength)
    x = np.clip(x, 0, 1) ** rng.uniform(1 - 0.3 * strength, 1 + 0.4 * strength)
    x = x + rng.normal(0, rng.uniform(0, 0.03 * strength), size=x.shape).astype(np.float32)
    return (np.clip(x, 0, 1) * 255).astype(np.uint8)


def skin_gain(
    img: np.ndarray, hand_mask: np.ndarray | None, rng: np.random.Generator, gain: tuple[float, float] | None, p: float = 0.5
) -> np.ndarray:
    """With probability ``p``, the skin pixels (``hand_mask``, :func:`skin_pixels`) times one gain drawn from ``gain``
    (and +-5 % per channel): skin tones beyond the training palette's, darker or lighter, on the same shapes.
    Draws nothing when ``gain`` is None."""
    if gain is None or hand_mask is None or rng.uniform() >= p:
        return img
    g = rng.uniform(*gain) * rng.uniform(0.95, 1.05, size=3)
    out = img.copy()
    out[hand_mask] = np.clip(out[hand_mask].astype(np.float32) * g, 0, 255).astype(np.uint8)
    return out


def warp(img: np.ndarray, M: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    interp = cv2.INTER_AREA if abs(M[0, 0]) < 1 else cv2.INTER_LINEAR
    return cv2.warpAffine(img, M.astype(np.float32), size, flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))


def map_box(box, M: np.ndarray):
    x0, y0, x1, y1 = box
    pts = np.array([[x0, y0, 1], [x1, y1, 1]], np.float64) @ M.T
    return (min(pts[0, 0], pts[1, 0]), min(pts[0, 1], pts[1, 1]), max(pts[0, 0], pts[1, 0]), max(pts[0, 1], pts[1, 1]))


def centernet_target(boxes: list, out_w: int, out_h: int, stride: int, in_w: int, in_h: int, min_sigma: float = 0.8):
    """Heatmap (1,H,W), regression (4,H,W) [off_x, off_y, log_w, log_h] and its mask (1,H,W) for boxes in input pixels."""
    heat = np.zeros((1, out_h, out_w), np.float32)
    reg = np.zeros((4, out_h, out_w), np.float32)
    mask = np.zeros((1, out_h, out_w), np.float32)
    ys, xs = np.mgrid[0:out_h, 0:out_w].astype(np.float32)
    for b in boxes:
        x0, y0, x1, y1 = (max(0.0, b[0]), max(0.0, b[1]), min(in_w, b[2]), min(in_h, b[3]))
        w, h = x1 - x0, y1 - y0
        if w < 2 or h < 2:
            continue
        cx, cy = (x0 + x1) / 2 / stride, (y0 + y1) / 2 / stride
        ix, iy = int(cx), int(cy)
        if not (0 <= ix < out_w and 0 <= iy < out_h):
            continue
        sx, sy = max(min_sigma, w / stride / 6), max(min_sigma, h / stride / 6)
        g = np.exp(-((xs - ix) ** 2 / (2 * sx * sx) + (ys - iy) ** 2 / (2 * sy * sy)))
        heat[0] = np.maximum(heat[0], g)
        heat[0, iy, ix] = 1.0
        reg[:, iy, ix] = (cx - ix, cy - iy, math.log(w), math.log(h))
        mask[0, iy, ix] = 1.0
    return heat, reg, mask


def centernet_loss(pred, heat, reg, mask):
    """Penalty-reduced focal loss on the heatmap + L1 on offsets and log sizes at the centres."""
    import torch

    p = pred[:, :1].clamp(1e-4, 1 - 1e-4)
    pos = heat.eq(1).float()
    neg = 1 - pos
    pos_loss = torch.log(p) * (1 - p) ** 2 * pos
    neg_loss = torch.log(1 - p) * p**2 * (1 - heat) ** 4 * neg
    n = pos.sum().clamp(min=1.0)
    focal = -(pos_loss.sum() + neg_loss.sum()) / n
    l1 = (torch.abs(pred[:, 1:] - reg) * mask).sum() / n
    return focal + l1, focal.detach(), l1.detach()
