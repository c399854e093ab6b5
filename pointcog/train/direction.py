"""Training the direction net (``pointcog train direction``): views of true pointing hands, von Mises-Fisher
loss, seeded; ONNX out; the net's and the geometry's concentrations fitted on a calibration set.

Every pointing frame with a visible hand gives ``variants`` pairs of views (pointcog.direction_net), their
centre moved by a normal jitter of ``JITTER`` box sizes and their depth reference by ``Z_JITTER`` m (the
detector's boxes and the segment's depth are not the truth's), rolled by up to ``ROLL_DEG``; each epoch
mirrors half of them and jitters their colour. The reference depth is the median depth of the true hand
mask; at run time it is the median depth of the hand segment.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pointcog import direction_net as N
from pointcog.console import progress_bar
from pointcog.data import Dataset

HAND_ID = 5
JITTER = 0.08
Z_JITTER = 0.02
ROLL_DEG = 12.0
#: Depth band edges (m, hand depth) of the fitted concentrations.
BAND_EDGES_M = (1.75, 3.0)

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Views:
    """Net inputs (n, 10, CROP, CROP) float16, targets (n, 3) unit vectors in the crop's frame, and per input
    its frame's (dataset, index), hand depth and split."""

    x: np.ndarray
    y: np.ndarray
    source: list[tuple[str, int]]
    z_hand: np.ndarray
    split: list[str]


def _roll_matrix(roll: float) -> np.ndarray:
    c, s = math.cos(roll), math.sin(roll)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def hand_depth(depth: np.ndarray, mask: np.ndarray) -> float | None:
    """Median depth of the true hand's pixels with a reading; None with fewer than 10 of them."""
    z = depth[(mask == HAND_ID) & (depth > 0)]
    return float(np.median(z)) if len(z) >= 10 else None


def frame_views(s: Any, rng: np.random.Generator | None, variants: int) -> tuple[list[np.ndarray], list[np.ndarray], float] | None:
    """``variants`` (input, target) pairs of one pointing sample (without ``rng``: one, unjittered)."""
    t = s.truth
    z = hand_depth(s.frame.depth, s.mask)
    if z is None or t.hand_box is None or t.ray_camera is None:
        return None
    xs, ys = [], []
    for _ in range(variants if rng is not None else 1):
        shift = tuple(rng.normal(0, JITTER, 2)) if rng is not None else (0.0, 0.0)
        dz = float(rng.normal(0, Z_JITTER)) if rng is not None else 0.0
        roll = math.radians(float(rng.uniform(-ROLL_DEG, ROLL_DEG))) if rng is not None else 0.0
        view = N.hand_view(s.frame.intrinsics, t.hand_box, z + dz, shift)
        xs.append(N.net_input(s.frame.rgb, s.frame.depth, s.frame.intrinsics, view, roll).astype(np.float16))
        ys.append(_roll_matrix(roll).T @ N.to_view(view, t.ray_camera.direction))
    return xs, ys, z


def collect(
    dirs: list[str], seed: int, variants: int, splits: tuple[str, ...] | None = None, log: Callable[[str], None] = logger.info
) -> Views:
    """The views of every pointing frame of ``dirs`` (jittered with ``variants`` > 0, else one plain view)."""
    rng = np.random.default_rng(seed) if variants > 0 else None
    xs, ys, src, zs, sp = [], [], [], [], []
    t0 = time.perf_counter()
    for d in dirs:
        data = Dataset(d, is_pointing=True, split=splits)
        for s in progress_bar(data, desc=f"views of {d}", unit="frame", leave=False):
            got = frame_views(s, rng, max(variants, 1))
            if got is None:
                continue
            fx, fy, z = got
            xs += fx
            ys += fy
            src += [(d, s.index)] * len(fx)
            zs += [z] * len(fx)
            sp += [s.info.split] * len(fx)
        log(f"direction: {d}: {len(xs)} views so far, {time.perf_counter() - t0:.0f} s")
    x = np.stack(xs) if xs else np.zeros((0, 2 * N.CHANNELS, N.CROP, N.CROP), np.float16)
    return Views(x, np.array(ys, np.float32).reshape(-1, 3), src, np.array(zs, np.float32), sp)


def vmf_nll(raw: Any, target: Any) -> Any:
    """Negative log-likelihood of unit targets under vMF(mu, kappa) from raw outputs (n, 4) (constants dropped)."""
    import torch

    mu = torch.nn.functional.normalize(raw[:, :3], dim=1)
    log_k = raw[:, 3].clamp(0.0, 10.0)
    k = log_k.exp()
    cos = (mu * target).sum(dim=1)
    return (k * (1 - cos) - log_k + torch.log1p(-torch.exp(-2 * k) + 1e-12)).mean(), cos


def _augment(x: Any, y: Any, gen: Any) -> tuple[Any, Any]:
    """Mirror half the batch (x -> -x of the direction) and jitter each sample's colour (gain, offset)."""
    import torch

    n = x.shape[0]
    flip = torch.rand(n, generator=gen) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(3), x)
    y = torch.where(flip[:, None], y * torch.tensor([-1.0, 1.0, 1.0]), y)
    rgb = [0, 1, 2, 5, 6, 7]
    gain = 1 + 0.2 * (torch.rand(n, 3, generator=gen) * 2 - 1)
    off = 0.3 * (torch.rand(n, 1, generator=gen) * 2 - 1)
    x = x.clone()
    x[:, rgb] = x[:, rgb] * gain.repeat(1, 2)[:, :, None, None] + off[:, :, None, None]
    return x, y


def _angles(net: Any, x: np.ndarray, y: np.ndarray, batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Angle errors (deg) and kappas of the net on views x with targets y."""
    import torch

    net.eval()
    outs = []
    with torch.no_grad():
        for b in range(0, len(x), batch):
            outs.append(net(torch.from_numpy(x[b : b + batch].astype(np.float32))).numpy())
    d, k = N.unit_and_kappa(np.concatenate(outs) if outs else np.zeros((0, 4)))
    cos = np.clip((d * y).sum(axis=1), -1, 1)
    return np.degrees(np.arccos(cos)), k


def fit(
    views: Views,
    val: Views | None,
    epochs: int,
    seed: int,
    threads: int,
    batch: int,
    lr: float,
    widths: tuple[int, ...],
    log: Callable[[str], None] = logger.info,
) -> tuple[Any, list[dict[str, float]]]:
    import torch

    from pointcog.train.nets import DirectionNet

    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    gen = torch.Generator().manual_seed(seed)
    net = DirectionNet(widths)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * ((len(views.x) + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rng = np.random.default_rng(seed)
    history = []
    t0 = time.perf_counter()
    with progress_bar(total=steps, desc="train direction", unit="batch", leave=False) as bar:
        for ep in range(epochs):
            net.train()
            order = rng.permutation(len(views.x))
            tot = 0.0
            for b0 in range(0, len(order), batch):
                idx = np.sort(order[b0 : b0 + batch])
                x, y = _augment(torch.from_numpy(views.x[idx].astype(np.float32)), torch.from_numpy(views.y[idx]), gen)
                loss, _ = vmf_nll(net(x), y)
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                tot += float(loss.detach()) * len(idx)
                bar.update(1)
            row = {"epoch": ep + 1, "loss": tot / max(len(order), 1), "seconds": time.perf_counter() - t0}
            if val is not None and len(val.x):
                err, _ = _angles(net, val.x, val.y)
                row.update(val_mean_deg=float(err.mean()), val_median_deg=float(np.median(err)))
            history.append(row)
            bar.set_postfix_str(f"epoch {ep + 1}/{epochs} loss {row['loss']:.3f}", refresh=False)
            log(
                f"[direction] epoch {ep + 1}/{epochs} loss {row['loss']:.3f}"
                + (f" val mean {row['val_mean_deg']:.2f} deg median {row['val_median_deg']:.2f}" if "val_mean_deg" in row else "")
                + f" {row['seconds']:.0f} s"
            )
    net.eval()
    return net, history


def _band_table(z: np.ndarray, one_minus_cos: np.ndarray) -> dict[str, Any]:
    """Concentration per depth band: ln 2 / median(1 - cos error) (the vMF's median for large kappa)."""
    band = np.searchsorted(BAND_EDGES_M, z)
    kappa = []
    for b in range(len(BAND_EDGES_M) + 1):
        v = one_minus_cos[band == b]
        kappa.append(round(float(math.log(2) / max(np.median(v), 1e-6)), 2) if len(v) else 1.0)
    return {"edges_m": list(BAND_EDGES_M), "kappa": kappa}


def calibrate(net_dir: Path, dirs: list[str], split: str | None = None, log: Callable[[str], None] = logger.info) -> dict[str, Any]:
    """Fit kappa_scale (the net's), the geometry's per-band kappa and the fusion gate on the pointing frames of
    ``dirs`` with true boxes, running the pipeline's own segmentation and direction code on them."""
    from pointcog import direction as D
    from pointcog import evaluation as E

    net = N.DirectionNet.load(net_dir)
    rows = []
    for d in dirs:
        for s in progress_bar(Dataset(d, is_pointing=True, split=split), desc=f"calibrate on {d}", unit="frame", leave=False):
            t = s.truth
            if t.hand_box is None or t.ray_camera is None:
                continue
            seg, centre = E._segment_with_boxes(s, E.segment_config_for("fused"), (t.hand_box, t.human_box))
            if not seg.found:
                continue
            pts = np.asarray(seg.points, np.float64)
            z_hand = float(np.median(pts[:, 2]))
            mu_i, k_i = net.predict(s.frame.rgb, s.frame.depth, s.frame.intrinsics, seg.box, z_hand)
            geo_i = D._geometry(pts, centre, D.DirectionConfig(method="finger+"), seg)
            rows.append((z_hand, t.ray_camera.direction, mu_i, k_i, geo_i))
    if not rows:
        raise ValueError(f"no pointing frames with a hand segment in {dirs} to calibrate on")
    z = np.array([r[0] for r in rows])
    truth = np.array([r[1] for r in rows])
    mu = np.array([r[2] for r in rows])
    kappa = np.array([r[3] for r in rows])
    geo_ok = np.array([r[4] is not None for r in rows])
    geo = np.array([r[4] if r[4] is not None else np.zeros(3) for r in rows])
    net_omc = 1 - np.clip((mu * truth).sum(axis=1), -1, 1)
    scale = float(math.log(2) / max(np.median(kappa * net_omc), 1e-9))
    geo_omc = 1 - np.clip((geo * truth).sum(axis=1), -1, 1)
    table = _band_table(z[geo_ok], geo_omc[geo_ok])
    cal = {"kappa_scale": round(scale, 4), "geometry_kappa": table}

    def mean_err(gate: float) -> float:
        errs = []
        for i in range(len(rows)):
            f = N.fuse(mu[i], kappa[i] * scale, geo[i] if geo_ok[i] else None, N.band_kappa(table, z[i]), gate)
            errs.append(math.degrees(math.acos(float(np.clip(f @ truth[i], -1, 1)))))
        return float(np.mean(errs))

    gates = {g: mean_err(g) for g in (10.0, 15.0, 20.0, 30.0, 45.0, 90.0)}
    cal["gate_deg"] = min(gates, key=lambda g: (gates[g], g))
    net_err = np.degrees(np.arccos(1 - net_omc))
    geo_err = np.degrees(np.arccos(1 - geo_omc[geo_ok]))
    cal["fitted_on"] = {
        "data": dirs,
        "split": split,
        "frames": len(rows),
        "learned_mean_deg": round(float(net_err.mean()), 3),
        "finger+_mean_deg": round(float(geo_err.mean()), 3) if len(geo_err) else None,
        "fused_mean_deg_by_gate": {str(g): round(v, 3) for g, v in gates.items()},
    }
    log(f"direction: calibrated on {len(rows)} frames: {json.dumps(cal)}")
    return cal


def train(
    data: str,
    out: str,
    epochs: int = 30,
    seed: int = 0,
    threads: int = 1,
    batch: int = 64,
    lr: float = 3e-3,
    variants: int = 4,
    calibration: str | None = None,
    widths: tuple[int, ...] = (16, 32, 64, 96),
    log: Callable[[str], None] = logger.info,
) -> dict[str, Any]:
    """Train on the train and val splits of the comma-separated dataset folders ``data`` (the val split is
    watched), export ``out``/direction.onnx, calibrate on ``calibration`` (default: the val frames' datasets)."""
    import torch

    from pointcog import models
    from pointcog.train.nets import export_onnx

    dirs = [d for d in str(data).split(",") if d]
    t0 = time.perf_counter()
    views = collect(dirs, seed, variants, ("train",), log)
    val = collect(dirs, seed, 0, ("val",), log)
    log(f"direction: {len(views.x)} training views, {len(val.x)} validation views ({time.perf_counter() - t0:.0f} s)")
    if not len(views.x):
        raise ValueError(f"no pointing frames with a visible hand in the train split of {data}")
    net, history = fit(views, val, epochs, seed, threads, batch, lr, widths, log)
    outp = Path(out) / "direction.onnx"
    outp.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(net, torch.zeros(1, 2 * N.CHANNELS, N.CROP, N.CROP), str(outp))
    torch.save(net.state_dict(), str(outp.with_suffix(".pt")))
    entry = models.entry("direction", outp)
    models.update_manifest(out, {"models": {"direction": entry}})
    cal = (
        calibrate(Path(out), [d for d in calibration.split(",") if d], None, log) if calibration else calibrate(Path(out), dirs, "val", log)
    )
    info = {
        "epochs": epochs,
        "seed": seed,
        "batch": batch,
        "lr": lr,
        "variants": variants,
        "views": len(views.x),
        "val_views": len(val.x),
        "seconds": round(time.perf_counter() - t0, 1),
        "widths": list(widths),
        "params": int(sum(p.numel() for p in net.parameters())),
        "data": dirs,
        "calibration_data": calibration,
        "history": [{k: round(v, 4) for k, v in r.items()} for r in history],
    }
    models.update_manifest(out, {"models": {"direction": {**entry, "calibration": cal, "training": info}}})
    (Path(out) / "direction.train.json").write_text(json.dumps({**info, "calibration": cal}, indent=1))
    return {**info, "calibration": cal}
