"""Training the pointing-gesture classifier (``pointcog train gesture``) on hand crops from ground-truth boxes,
jittered like a detector's boxes; seeded; binary cross-entropy (Eq. 2.1); exports ONNX."""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pointcog import gesture as G
from pointcog.console import progress_bar
from pointcog.detect import normalise
from pointcog.train.common import Frames, colour_jitter, load_frames, warp

WIDTHS = (24, 48, 96, 128)

logger = logging.getLogger(__name__)


def crop_sample(fr: Frames, i: int, rng: np.random.Generator, augment: bool) -> np.ndarray:
    b = np.array(fr.hand[i], np.float64)
    if augment:
        w, h = b[2] - b[0], b[3] - b[1]
        b = b + rng.normal(0, 0.05, 4) * np.array([w, h, w, h])
    x0, y0, side = G.hand_square(tuple(b))
    if augment:
        side *= rng.uniform(0.85, 1.2)
    s = G.INPUT / side
    M = np.array([[s, 0, -x0 * s], [0, s, -y0 * s]], np.float64)
    if augment and rng.uniform() < 0.5:
        M = np.array([[-1, 0, G.INPUT], [0, 1, 0]], np.float64) @ np.vstack([M, [0, 0, 1]])
    img = fr.rgb[i]
    if augment and rng.uniform() < 0.2:  # far hands: render at a lower resolution, then upsample
        f = rng.uniform(0.3, 0.8)
        M2 = M.copy()
        M2[:, :] *= f
        small = warp(img, M2, (max(4, int(G.INPUT * f)), max(4, int(G.INPUT * f))))
        x = np.asarray(__import__("cv2").resize(small, (G.INPUT, G.INPUT), interpolation=1))
    else:
        x = warp(img, M, (G.INPUT, G.INPUT))
    if augment:
        x = colour_jitter(x, rng, 0.6)
    return normalise(x)


def train(
    data: str,
    out: str,
    epochs: int = 25,
    seed: int = 0,
    threads: int = 1,
    batch: int = 64,
    lr: float = 3e-3,
    init: str | None = None,
    log: Callable[[str], None] = logger.info,
) -> dict:
    import torch

    from pointcog.train.nets import GestureNet, export_onnx, freeze_batchnorm, warm_start

    fr = load_frames(data, ("train", "val"))
    keep = [i for i, h in enumerate(fr.hand) if h is not None]
    tr = [i for i in keep if fr.split[i] == "train"]
    va = [i for i in keep if fr.split[i] == "val"]
    y = np.array(fr.pointing, np.float32)
    log(f"gesture: {len(tr)} training crops ({int(y[tr].sum())} pointing), {len(va)} validation crops")
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    net = GestureNet(WIDTHS)
    # warm start from an earlier run's gesture.pt or a model folder's gesture.onnx (BatchNorms then frozen)
    frozen_bn = warm_start(net, init, "gesture", torch.zeros(1, 3, G.INPUT, G.INPUT), log) if init else False
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    n_pos = int(sum(y[i] > 0.5 for i in tr))
    per_epoch = 2 * max(n_pos, len(tr) - n_pos) if 0 < n_pos < len(tr) else len(tr)  # class-balanced epochs
    steps = epochs * ((per_epoch + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rng = np.random.default_rng(seed)
    lossf = torch.nn.BCEWithLogitsLoss()
    xv = torch.from_numpy(np.stack([crop_sample(fr, i, rng, False) for i in va])) if va else None
    t0 = time.perf_counter()
    with progress_bar(total=steps, desc="train gesture", unit="batch", leave=False) as bar:
        for ep in range(epochs):
            net.train()
            if frozen_bn:
                freeze_batchnorm(net)
            # class-balanced epoch: every crop once, the rarer class drawn again until both are equally frequent
            pos = [i for i in tr if y[i] > 0.5]
            neg = [i for i in tr if y[i] <= 0.5]
            few, many = (pos, neg) if len(pos) < len(neg) else (neg, pos)
            extra = list(rng.choice(few, size=len(many) - len(few), replace=True)) if few and len(many) > len(few) else []
            order = rng.permutation(np.array(tr + extra))
            tot = 0.0
            for b0 in range(0, len(order), batch):
                idx = order[b0 : b0 + batch]
                x = torch.from_numpy(np.stack([crop_sample(fr, int(i), rng, True) for i in idx]))
                t = torch.from_numpy(y[idx])[:, None]
                loss = lossf(net.logits(x), t)
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                tot += float(loss.detach()) * len(idx)
                bar.update(1)
            msg = f"[gesture] epoch {ep + 1}/{epochs} loss {tot / len(order):.4f}"
            if xv is not None:
                net.eval()
                with torch.no_grad():
                    acc = float(((net(xv)[:, 0].numpy() >= 0.5) == (y[va] > 0.5)).mean())
                msg += f" val acc {100 * acc:.1f}%"
            bar.set_postfix_str(f"epoch {ep + 1}/{epochs} loss {tot / len(order):.4f}", refresh=False)
            log(msg + f" {time.perf_counter() - t0:.0f} s")
    net.eval()
    outp = Path(out) / "gesture.onnx"
    outp.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(net, torch.zeros(1, 3, G.INPUT, G.INPUT), str(outp))
    torch.save(net.state_dict(), str(outp.with_suffix(".pt")))
    info = {
        "epochs": epochs,
        "seed": seed,
        "batch": batch,
        "lr": lr,
        "crops": len(tr),
        "seconds": round(time.perf_counter() - t0, 1),
        "params": int(sum(p.numel() for p in net.parameters())),
        "data": str(data),
        "init": init,
    }
    (Path(out) / "gesture.train.json").write_text(json.dumps(info, indent=1))
    return info
