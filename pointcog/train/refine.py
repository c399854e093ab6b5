"""Training the box refiners (``pointcog train refiner [--kind hand|human]``): the detector's second stages.

Why a second stage. The one-shot hand net finds nearly every hand (a candidate with IoU >= 0.3) but many of
its misses are boxes in the right place with the wrong extent (the forearm taken in, a fingertip left out), and its score
cannot tell the gesturing hand from the other hand or
a skin-coloured patch well. The refiner looks again at each candidate at a resolution set by the candidate
itself (a square of twice its longer side, resampled to ``--refine-input`` pixels a side: 64 by default,
96 for the shipped hand refiner, so a 12-pixel far hand is magnified 4x) and outputs P(this is the gesturing
hand) and the four box edges' corrections (Cascade R-CNN's idea, on a CPU budget: the crop through a small
depthwise-separable CNN, a fraction of a millisecond a candidate).

Training samples (seeded): on each training frame, the shipped detector's own candidates (low threshold,
so the false ones the refiner must reject are the detector's real mistakes), each also jittered, plus
jittered ground-truth boxes (centre shifts, independent log-scale on width and height, small and large,
and long boxes that take in the forearm). Label: IoU with the gesturing hand's box >= ``POSITIVE_IOU``; regression
target: the truth box's edges minus the candidate's, in crop units (positives whose truth lies in the
crop only). Online augmentation: mirroring (edges mirrored) and photometric jitter with hue rotation.

The human refiner (``--kind human``) is the same net and recipe on the human net's candidates, on a square of
1.3x the candidate's longer side: the first stage sees the frame at 160x120, where a lamp or a coat stand
looks like a standing body and a person cut off by the image border gets a box of the wrong extent (most
human misses are these). Label: IoU >= 0.4 with the human.

RGB-D (``--depth``): a fourth input channel, the registered depth on the same square relative to the candidate
box's median depth (:func:`pointcog.detect.refine_depth_plane`); the net is written as ``{kind}_refine_rgbd.onnx``
and used in place of the RGB one on frames that come with depth. Its samples are built
folder by folder (each frame's depth read as it is used), so the frames' depth is never held all at once.

The figures of each refiner release are in docs/experiment-log.md.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pointcog import detect as D
from pointcog.console import progress_bar
from pointcog.data import frame_path, read_png
from pointcog.train.common import Frames, colour_jitter, load_frames, skin_gain

WIDTHS = (16, 32, 64, 96)
POSITIVE_IOU = {"hand": 0.2, "human": 0.4}  # a candidate overlapping the truth this much is positive (and regressed)
#: Jittered truth boxes per frame with a hand: (centre shift, log-scale) standard deviations, in box sizes;
#: small ones like the detector's usual error, large ones like its misses (a fingertip, half a hand)
GT_JITTERS = ((0.12, 0.2), (0.12, 0.2), (0.3, 0.4), (0.3, 0.4))
PROPOSAL_JITTERS = 1  # jittered copies of each detector candidate
COLOUR = dict(strength=0.75, sat_max=2.0, hue_deg=12.0)  # photometric jitter (pointcog.train.common.colour_jitter)

logger = logging.getLogger(__name__)


def _jitter(box: np.ndarray, rng: np.random.Generator, shift: float, scale: float) -> np.ndarray:
    x0, y0, x1, y1 = box
    w, h = max(x1 - x0, 1.0), max(y1 - y0, 1.0)
    cx, cy = (x0 + x1) / 2 + rng.normal(0, shift) * w, (y0 + y1) / 2 + rng.normal(0, shift) * h
    w, h = w * np.exp(rng.normal(0, scale)), h * np.exp(rng.normal(0, scale))
    return np.array([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])


def _forearm_box(box: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The truth box stretched along one side (a box that took in the forearm or a sleeve)."""
    b = box.copy()
    w, h = b[2] - b[0], b[3] - b[1]
    side = int(rng.integers(4))
    grow = rng.uniform(0.4, 1.5) * (w if side in (0, 2) else h)
    b[side] += -grow if side < 2 else grow
    return b


def truth_boxes(fr: Frames, i: int, kind: str) -> list[np.ndarray]:
    """Frame ``i``'s truth boxes of the refiner's ``kind``: the gesturing hand's, or every person's (the one who
    gestures first, then the bystanders)."""
    boxes = [fr.hand[i]] if kind == "hand" else [fr.human[i], *(fr.others[i] if i < len(fr.others) else ())]
    return [np.asarray(b, np.float64) for b in boxes if b is not None]


def best_truth(box: np.ndarray, truths: list[np.ndarray]) -> tuple[np.ndarray | None, float]:
    """(the truth box ``box`` overlaps most, that IoU); (None, 0) without truth boxes."""
    if not truths:
        return None, 0.0
    overlaps = D.iou(box, np.stack(truths))[0]
    k = int(np.argmax(overlaps))
    return truths[k], float(overlaps[k])


def candidates(
    fr: Frames, i: int, detector: D.Detector | None, rng: np.random.Generator, kind: str = "hand", depth: np.ndarray | None = None
) -> list[np.ndarray]:
    """Candidate boxes of frame ``i``: the detector's (and jittered copies) plus jittered truth boxes."""
    from dataclasses import replace

    out: list[np.ndarray] = []
    if detector is not None:
        if kind == "hand":  # the hands as the deployed first stage finds them (humans refined, if it does that)
            cfg = replace(detector.config, hand_threshold=0.05, hand_candidate_threshold=0.05, max_hands=5, refine_weight=0.0)
        else:
            cfg = replace(detector.config, human_threshold=0.05, max_humans=6, human_refine_weight=0.0)
        boxes, _ = detector.run(fr.rgb[i], cfg, depth=depth).of(kind)
        for b in boxes:
            out.append(np.asarray(b, np.float64))
            out += [_jitter(np.asarray(b, np.float64), rng, 0.1, 0.15) for _ in range(PROPOSAL_JITTERS)]
    for t in truth_boxes(fr, i, kind):
        out += [_jitter(t, rng, shift, scale) for shift, scale in GT_JITTERS]
        out.append(_forearm_box(t, rng))  # hand: the forearm taken in; human: a neighbouring object taken in
    return [b for b in out if b[2] - b[0] >= 2 and b[3] - b[1] >= 2]


def build_samples(
    fr: Frames,
    idx: list[int],
    detector: D.Detector | None,
    seed: int,
    kind: str = "hand",
    side: int = D.REFINE_INPUT,
    depth_of: Callable[[int], np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Crops (N,side,side,3) uint8, labels (N,), regression targets (N,4) and their mask (N,) for frames ``idx``
    (and the hands' pixels in each crop (N,side,side) when the frames carry hand masks; with ``depth_of``, frame
    i -> its depth in metres, each crop's depth plane (N,side,side) float16 as "d")."""
    rng = np.random.default_rng(seed)
    crops, labels, targets, reg, hands, planes = [], [], [], [], [], []
    positive = POSITIVE_IOU[kind]
    for i in progress_bar(idx, desc=f"{kind} candidates", unit="frame", leave=False):
        truths = truth_boxes(fr, i, kind)
        depth = None if depth_of is None else depth_of(i)
        for b in candidates(fr, i, detector, rng, kind, depth):
            sq = D.refine_square(tuple(b), *D.REFINE_SQUARES[kind])
            crops.append(D.warp_crop(fr.rgb[i], *sq, size=side))
            if depth is not None:
                planes.append(D.refine_depth_plane(depth, b, sq, side).astype(np.float16))
            if fr.hand_mask:
                hands.append(D.warp_crop(fr.hand_mask[i].astype(np.uint8), *sq, size=side, nearest=True) > 0)
            truth, o = best_truth(b, truths)  # one-person frames: the person's box, as before bystanders
            labels.append(o >= positive)
            if truth is not None:
                tc, bc = D.to_crop(truth, sq), D.to_crop(b, sq)
                targets.append((tc - bc) * D.REFINE_GAIN)
                reg.append(o >= positive and -0.25 <= tc.min() and tc.max() <= 1.25)
            else:
                targets.append(np.zeros(4))
                reg.append(False)
    out = {"x": np.stack(crops), "y": np.array(labels, np.float32), "t": np.array(targets, np.float32), "m": np.array(reg, np.float32)}
    if hands:
        out["hands"] = np.stack(hands)
    if depth_of is not None:
        out["d"] = np.stack(planes) if planes else np.zeros((0, side, side), np.float16)
    return out


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def depth_samples(
    data: str, detector: D.Detector, seed: int, kind: str, side: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], int, int]:
    """RGB-D training and validation samples of ``data`` (comma-separated folders), one folder at a time: each
    folder's frames are loaded, turned into candidates with their depth planes (each frame's depth read from its
    PNG as it is used) and dropped. Returns (train, val, training frames, validation frames)."""
    train_parts, val_parts, n_tr, n_va = [], [], 0, 0
    for k, folder in enumerate(f for f in str(data).split(",") if f):
        fr = load_frames(folder, ("train", "val"))

        def depth_of(i: int, fr: Frames = fr, folder: str = folder) -> np.ndarray:
            return read_png(Path(folder) / frame_path("depth", fr.index[i]), 1, np.uint16).astype(np.float32) / np.float32(1000.0)

        S, V, n, m = split_samples(fr, detector, seed + 10 * k, kind, side, depth_of)
        train_parts.append(S)
        val_parts.append(V)
        n_tr, n_va = n_tr + n, n_va + m
    return _concat(train_parts), _concat(val_parts), n_tr, n_va


def split_samples(
    fr: Frames, detector: D.Detector, seed: int, kind: str, side: int, depth_of: Callable[[int], np.ndarray] | None = None
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], int, int]:
    """(train samples, val samples, train frames, val frames) of the frames ``fr`` (seeds ``seed`` and ``seed + 1``)."""
    tr = [i for i in range(len(fr.rgb)) if fr.split[i] == "train"]
    va = [i for i in range(len(fr.rgb)) if fr.split[i] == "val"]
    S = build_samples(fr, tr, detector, seed, kind, side, depth_of)
    V = build_samples(fr, va, detector, seed + 1, kind, side, depth_of)
    return S, V, len(tr), len(va)


def net_input(crop: np.ndarray, plane: np.ndarray | None) -> np.ndarray:
    """(3 or 4, s, s) float32: the normalised crop, with its depth plane as a fourth channel when given."""
    x = D.normalise(crop)
    return x if plane is None else np.concatenate([x, np.asarray(plane, np.float32)[None]])


def _augment(
    x: np.ndarray,
    t: np.ndarray,
    rng: np.random.Generator,
    hands: np.ndarray | None = None,
    skin: tuple[float, float] | None = None,
    plane: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A crop, its edge targets and its depth plane (if any), mirrored at random, the crop colour-jittered and
    the plane given reading noise (the draws of an RGB sample are those it had before planes existed)."""
    x = skin_gain(x, hands, rng, skin)
    if rng.uniform() < 0.5:
        x = x[:, ::-1]
        t = D.mirror_edges(t).astype(np.float32)
        plane = None if plane is None else plane[:, ::-1]
    x = colour_jitter(np.ascontiguousarray(x), rng, **COLOUR)
    if plane is not None:
        plane = np.asarray(plane, np.float32) + rng.normal(0, 0.05, plane.shape).astype(np.float32)
    return x, t, plane


def train(
    data: str,
    out: str,
    epochs: int = 12,
    seed: int = 0,
    threads: int = 1,
    batch: int = 128,
    lr: float = 3e-3,
    models_dir: str | None = None,
    skin: tuple[float, float] | None = None,
    kind: str = "hand",
    side: int = D.REFINE_INPUT,
    init: str | None = None,
    log: Callable[[str], None] = logger.info,
    depth: bool = False,
) -> dict:
    """Train on the train split of ``data`` (comma-separated folders are joined) with candidates from the
    detector in ``models_dir`` (default: the shipped one); write {kind}_refine.onnx into ``out``. ``skin``: half
    the crops see the hands' pixels times a gain from this range (reads the instance masks). ``side``: the
    net's input, a multiple of 16 (the crop is resampled to side x side; run time reads it from the file).
    ``init``: a folder holding an earlier run's {kind}_refine.pt of the same side, or a model folder with its
    {kind}_refine.onnx (e.g. assets/models; its BatchNorms then stay frozen), to start from. ``depth``: the RGB-D
    refiner (``{kind}_refine_rgbd``; from an RGB ``init`` the depth channel's stem weights start at zero)."""
    if side < 32 or side % 16:
        raise ValueError(f"refiner input side {side}: use a multiple of 16, at least 32 (default {D.REFINE_INPUT})")
    if depth and skin is not None:
        raise ValueError("--depth: an RGB-D refiner is trained without --skin-gain")
    name = f"{kind}_refine_rgbd" if depth else f"{kind}_refine"
    start_name = _init_name(init, kind, depth) if init else name
    import torch

    from pointcog import models
    from pointcog.train.nets import RefineNet, export_onnx, freeze_batchnorm, init_channels, warm_start, widen_stem

    t_all = time.perf_counter()
    det = D.Detector.load(models_dir, threads=threads)
    det_sha = {k: models.load_manifest(models_dir)["models"][k]["sha256"] for k in ("human", "hand")}
    if depth:
        S, V, n_tr, _ = depth_samples(data, det, seed, kind, side)
    else:
        fr = load_frames(data, ("train", "val"), masks=skin is not None)
        S, V, n_tr, _ = split_samples(fr, det, seed, kind, side)
        del fr
    n = len(S["y"])
    log(
        f"{name}: {n_tr} training frames -> {n} candidates ({int(S['y'].sum())} positive), "
        f"{len(V['y'])} validation candidates; {time.perf_counter() - t_all:.0f} s"
    )
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    cin = 4 if depth else 3
    start = init_channels(init, start_name) if init else cin
    net = RefineNet(WIDTHS, side=side, cin=start)
    frozen_bn = warm_start(net, init, start_name, torch.zeros(1, start, side, side), log) if init else False
    if start != cin:
        widen_stem(net, cin)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * ((n + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rng = np.random.default_rng(seed + 2)
    bce = torch.nn.BCEWithLogitsLoss()
    xv = torch.from_numpy(np.stack([net_input(c, V["d"][j] if depth else None) for j, c in enumerate(V["x"])]))
    t0 = time.perf_counter()
    with progress_bar(total=steps, desc=f"train {kind} refiner", unit="batch", leave=False) as bar:
        for ep in range(epochs):
            net.train()
            if frozen_bn:
                freeze_batchnorm(net)
            order = rng.permutation(n)
            tot = 0.0
            for b0 in range(0, n, batch):
                idx = order[b0 : b0 + batch]
                pairs = [
                    _augment(S["x"][j], S["t"][j], rng, S["hands"][j] if skin else None, skin, S["d"][j] if depth else None) for j in idx
                ]
                x = torch.from_numpy(np.stack([net_input(p[0], p[2]) for p in pairs]))
                tt = torch.from_numpy(np.stack([p[1] for p in pairs]))
                y, m = torch.from_numpy(S["y"][idx]), torch.from_numpy(S["m"][idx])
                o = net(x)
                reg = (torch.nn.functional.smooth_l1_loss(o[:, 1:], tt, reduction="none", beta=0.1).sum(1) * m).sum() / m.sum().clamp(min=1)
                loss = bce(o[:, 0], y) + reg
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                tot += float(loss.detach()) * len(idx)
                bar.update(1)
            net.eval()
            with torch.no_grad():
                ov = torch.cat([net(xv[k : k + 512]) for k in range(0, len(xv), 512)]).numpy()
            acc = float(((ov[:, 0] > 0) == (V["y"] > 0.5)).mean())
            mv = V["m"] > 0
            err = float(np.abs(ov[mv, 1:] - V["t"][mv]).mean() / D.REFINE_GAIN) if mv.any() else float("nan")
            bar.set_postfix_str(f"epoch {ep + 1}/{epochs} loss {tot / n:.4f}", refresh=False)
            log(
                f"[{kind} refiner] epoch {ep + 1}/{epochs} loss {tot / n:.4f} val acc {100 * acc:.1f}% val edge error {err:.4f} "
                f"(crop units) {time.perf_counter() - t0:.0f} s"
            )
    outp = Path(out) / f"{name}.onnx"
    outp.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(net, torch.zeros(1, cin, side, side), str(outp))
    torch.save(net.state_dict(), str(outp.with_suffix(".pt")))
    info = {
        "epochs": epochs,
        "seed": seed,
        "batch": batch,
        "lr": lr,
        "candidates": n,
        "frames": n_tr,
        "positives": int(S["y"].sum()),
        "input": side,
        "init": init,
        "seconds": round(time.perf_counter() - t_all, 1),
        "params": int(sum(p.numel() for p in net.parameters())),
        "data": str(data),
        "detector_sha256": det_sha,
        "val_accuracy": round(acc, 4),
        "val_edge_error": round(err, 4),
        "skin_gain": None if skin is None else list(skin),
        "channels": cin,
    }
    (Path(out) / f"{name}.train.json").write_text(json.dumps(info, indent=1))
    return info


def _init_name(init: str, kind: str, depth: bool) -> str:
    """The model in ``init`` to start from: an RGB-D run's own net where there is one, else the RGB one."""
    names = [f"{kind}_refine_rgbd", f"{kind}_refine"] if depth else [f"{kind}_refine"]
    for name in names:
        if any((Path(init) / f"{name}.{ext}").exists() for ext in ("pt", "onnx")):
            return name
    raise FileNotFoundError(
        f"--init {init}: no {' or '.join(f'{n}.pt or {n}.onnx' for n in names)} there "
        f"(a folder written by pointcog train refiner, or a model folder)"
    )
