"""Training the two detector nets (``pointcog train detector``): the human net on the downscaled frame,
the hand net on crops around (jittered ground-truth) human boxes. CPU torch, seeded, exports ONNX."""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pointcog import detect as D
from pointcog.console import progress_bar
from pointcog.train.common import (
    Frames,
    centernet_loss,
    centernet_target,
    colour_jitter,
    load_frames,
    map_box,
    skin_gain,
    warp,
)

HUMAN_WIDTHS = (16, 32, 64, 128)
HAND_WIDTHS = (16, 32, 64, 112)
JITTER = 0.75  # strength of the photometric jitter
#: Extra photometric range of the hand net's training (``--sat-max``, ``--hue-deg``; None/0: the original jitter)
HAND_SAT_MAX: float | None = None
HAND_HUE_DEG = 0.0
HAND_TRAIN = 128  # the hand net is fully convolutional: it trains on HAND_TRAIN-square windows of its crop

logger = logging.getLogger(__name__)


#: Share of the human net's training samples that show a group (``--human-groups``; 0: one person a frame).
HUMAN_GROUPS = 0.0
GROUP_SIZES = (2, 3)  # people side by side in a group sample


def group_image(
    fr: Frames, i: int, rng: np.random.Generator, k: int, skin: tuple[float, float] | None = None
) -> tuple[np.ndarray, list[tuple[float, float, float, float]]] | None:
    """``k`` people side by side, as in a photo of a group: frame ``i`` and ``k - 1`` random others, each cut to
    a full-height strip ``W // k`` wide that holds its whole person box, the strips joined left to right (the
    last column repeated out to the frame's width); (image, the people's boxes), or None where a drawn frame
    has no person or one too wide for its strip (the caller then shows frame ``i`` alone)."""
    H, W = fr.rgb[i].shape[:2]
    strip = W // k
    picks = [i, *(int(j) for j in rng.integers(0, len(fr.rgb), size=k - 1))]
    parts, boxes = [], []
    for n, j in enumerate(picks):
        b = fr.human[j]
        if b is None or fr.rgb[j].shape[:2] != (H, W) or b[2] - b[0] > strip - 8 or _others(fr, j):
            return None
        lo, hi = max(0.0, b[2] + 4 - strip), min(float(W - strip), b[0] - 4)
        x0 = int(np.clip(round(rng.uniform(lo, hi)) if hi > lo else round((lo + hi) / 2), 0, W - strip))
        img = fr.rgb[j] if skin is None else skin_gain(fr.rgb[j], fr.hand_mask[j], rng, skin)
        parts.append(img[:, x0 : x0 + strip])
        dx = n * strip - x0
        boxes.append((b[0] + dx, b[1], b[2] + dx, b[3]))
    canvas = np.concatenate(parts, axis=1)
    if canvas.shape[1] < W:
        canvas = np.pad(canvas, ((0, 0), (0, W - canvas.shape[1]), (0, 0)), mode="edge")
    return canvas, boxes


def _others(fr: Frames, i: int) -> list[tuple[float, float, float, float]]:
    """Frame ``i``'s bystanders' person boxes (none where the frames were built without them)."""
    return list(fr.others[i]) if i < len(fr.others) else []


def human_sample(
    fr: Frames,
    i: int,
    rng: np.random.Generator,
    augment: bool,
    sat_max: float | None = None,
    hue_deg: float = 0.0,
    skin: tuple[float, float] | None = None,
    groups: float = HUMAN_GROUPS,
):
    """One human-net sample: the frame scaled (and in training shifted, zoomed, mirrored) to the net's input, every
    visible person (the bystanders too) a target; in training, a ``groups`` share of the samples are
    :func:`group_image` composites (of one-person frames: a strip would cut a bystander without its box)."""
    group = None
    if augment and groups > 0 and rng.uniform() < groups:
        group = group_image(fr, i, rng, int(rng.choice(GROUP_SIZES)), skin)
    if group is not None:
        img, people = group
    else:
        img = fr.rgb[i]
        if augment and skin is not None:
            img = skin_gain(img, fr.hand_mask[i], rng, skin)
        person = fr.human[i]
        people = ([] if person is None else [person]) + _others(fr, i)
    H, W = img.shape[:2]
    z = rng.uniform(0.8, 1.3) if augment else 1.0
    s = sx = D.HUMAN_INPUT[0] / W * z
    # frame point p -> (sx*x, s*y) + t; keep the frame roughly in view
    tx = rng.uniform(min(0, D.HUMAN_INPUT[0] - W * sx), max(0, D.HUMAN_INPUT[0] - W * sx)) if augment else 0.0
    ty = rng.uniform(min(0, 120 - H * s), max(0, 120 - H * s)) if augment else 0.0
    flip = augment and rng.uniform() < 0.5
    M = np.array([[sx, 0, tx], [0, s, ty]], np.float64)
    if flip:
        M = np.array([[-1, 0, D.HUMAN_INPUT[0]], [0, 1, 0]], np.float64) @ np.vstack([M, [0, 0, 1]])
    x = warp(img, M, D.HUMAN_INPUT)
    x[120:] = 0
    if augment:
        x = colour_jitter(x, rng, JITTER, sat_max=sat_max, hue_deg=hue_deg)
    boxes = [map_box(b, M) for b in people]
    heat, reg, mask = centernet_target(boxes, D.HUMAN_INPUT[0] // 4, D.HUMAN_INPUT[1] // 4, 4, D.HUMAN_INPUT[0], 120)
    return D.normalise(x), heat, reg, mask


def hand_sample(
    fr: Frames,
    i: int,
    rng: np.random.Generator,
    augment: bool,
    side_in: int = D.HAND_INPUT,
    window: int = HAND_TRAIN,
    sat_max: float | None = None,
    hue_deg: float = 0.0,
    skin: tuple[float, float] | None = None,
):
    """One hand-net sample: the crop around the (jittered) human box at ``side_in`` pixels, in training a
    ``window``-square part of it holding the hand's centre; ``skin``: the hands' gain range (needs masks)."""
    img = fr.rgb[i]
    if augment and skin is not None:
        img = skin_gain(img, fr.hand_mask[i], rng, skin)
    H, W = img.shape[:2]
    hb = fr.human[i]
    u = rng.uniform() if augment else 1.0
    if hb is None or u < 0.08:
        x0, y0, side = D.whole_frame_square(W, H)
    elif u < 0.16:
        side = rng.uniform(96, 400)
        x0, y0 = rng.uniform(-side / 4, W - side * 0.75), rng.uniform(-side / 4, H - side * 0.75)
    else:
        b = np.array(hb, np.float64)
        if augment:  # detector-like noise on the human box
            w, h = b[2] - b[0], b[3] - b[1]
            b = b + rng.normal(0, 0.05, 4) * np.array([w, h, w, h])
        x0, y0, side = D.crop_square(tuple(b), W, H)
        if augment:
            side *= rng.uniform(0.9, 1.12)
    s = side_in / side
    M = np.array([[s, 0, -x0 * s], [0, s, -y0 * s]], np.float64)
    if augment and rng.uniform() < 0.5:
        M = np.array([[-1, 0, side_in], [0, 1, 0]], np.float64) @ np.vstack([M, [0, 0, 1]])
    size = side_in
    if augment:  # a window of the crop, holding the hand's centre when there is one
        size, slack = window, side_in - window
        lo, hi = 0.0, float(slack)
        if fr.hand[i] is not None:
            hbx = map_box(fr.hand[i], M)
            cx, cy = (hbx[0] + hbx[2]) / 2, (hbx[1] + hbx[3]) / 2
            ox = rng.uniform(*sorted((np.clip(cx - size + 16, 0, slack), np.clip(cx - 16, 0, slack))))
            oy = rng.uniform(*sorted((np.clip(cy - size + 16, 0, slack), np.clip(cy - 16, 0, slack))))
        else:
            ox, oy = rng.uniform(lo, hi), rng.uniform(lo, hi)
        M = M.copy()
        M[:, 2] -= np.round(np.array([ox, oy]) / 4) * 4  # whole cells keep the stride grid
    x = warp(img, M, (size, size))
    if augment:
        x = colour_jitter(x, rng, JITTER, sat_max=sat_max, hue_deg=hue_deg)
    boxes = [] if fr.hand[i] is None else [map_box(fr.hand[i], M)]
    n = size // 4
    heat, reg, mask = centernet_target(boxes, n, n, 4, size, size)
    return D.normalise(x), heat, reg, mask


def train_net(
    kind: str,
    fr: Frames,
    out_path: Path,
    epochs: int,
    seed: int,
    batch: int = 32,
    lr: float = 4e-3,
    threads: int = 1,
    init: str | None = None,
    hand_input: int = D.HAND_INPUT,
    hand_window: int = HAND_TRAIN,
    sat_max: float | None = HAND_SAT_MAX,
    hue_deg: float = HAND_HUE_DEG,
    skin: tuple[float, float] | None = None,
    hand_head: str = "conv",
    groups: float = HUMAN_GROUPS,
    log: Callable[[str], None] = logger.info,
) -> dict:
    """``hand_input``: side of the hand net's crop (exported as its fixed input size, which the detector reads back);
    ``hand_head``: the hand net's head (:class:`~pointcog.train.nets.CenterNet`); ``groups``: :func:`human_sample`'s."""
    import functools

    import torch

    from pointcog.train.nets import CenterNet, export_onnx, freeze_batchnorm, warm_start

    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    if kind == "human":
        net = CenterNet(HUMAN_WIDTHS, deep=True, size_prior=60.0)
        sample = functools.partial(human_sample, sat_max=sat_max, hue_deg=hue_deg, skin=skin, groups=groups)
        shape = (1, 3, D.HUMAN_INPUT[1], D.HUMAN_INPUT[0])
    else:
        net = CenterNet(HAND_WIDTHS, size_prior=20.0, head=hand_head)
        sample = functools.partial(
            hand_sample, side_in=hand_input, window=min(hand_window, hand_input), sat_max=sat_max, hue_deg=hue_deg, skin=skin
        )
        shape = (1, 3, hand_input, hand_input)
    frozen_bn = warm_start(net, init, kind, torch.zeros(shape), log) if init else False
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    n = len(fr.rgb)
    steps = epochs * ((n + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    with progress_bar(total=steps, desc=f"train {kind}", unit="batch", leave=False) as bar:
        for ep in range(epochs):
            net.train()
            if frozen_bn:
                freeze_batchnorm(net)
            order = rng.permutation(n)
            tot = foc = l1s = 0.0
            for b0 in range(0, n, batch):
                items = [sample(fr, int(i), rng, True) for i in order[b0 : b0 + batch]]
                x, heat, reg, mask = (torch.from_numpy(np.stack(v)) for v in zip(*items))
                loss, f, l1 = centernet_loss(net(x), heat, reg, mask)
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                tot += float(loss.detach()) * len(items)
                foc += float(f) * len(items)
                l1s += float(l1) * len(items)
                bar.update(1)
            bar.set_postfix_str(f"epoch {ep + 1}/{epochs} loss {tot / n:.4f}", refresh=False)
            log(
                f"[{kind}] epoch {ep + 1}/{epochs} loss {tot / n:.4f} (focal {foc / n:.4f}, l1 {l1s / n:.4f}) "
                f"{time.perf_counter() - t0:.0f} s"
            )
            if ep + 1 < epochs and ep + 1 >= epochs // 2:  # a usable checkpoint should the run be stopped
                net.eval()
                out_path.parent.mkdir(parents=True, exist_ok=True)
                torch.save(net.state_dict(), str(out_path.with_suffix(f".epoch{ep + 1}.pt")))
    net.eval()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(net, torch.zeros(shape), str(out_path))
    torch.save(net.state_dict(), str(out_path.with_suffix(".pt")))
    info: dict[str, Any] = {
        "epochs": epochs,
        "seed": seed,
        "batch": batch,
        "lr": lr,
        "frames": n,
        "init": init,
        "seconds": round(time.perf_counter() - t0, 1),
        "params": int(sum(p.numel() for p in net.parameters())),
    }
    info.update(sat_max=sat_max, hue_deg=hue_deg)
    if kind == "hand":
        info.update(input=hand_input, window=min(hand_window, hand_input))
        if hand_head != "conv":
            info["head"] = hand_head
    if skin is not None:
        info["skin_gain"] = list(skin)
    if kind == "human" and groups > 0:
        info["groups"] = groups
    return info


def train(
    data: str,
    out: str,
    epochs: int = 30,
    seed: int = 0,
    only: str | None = None,
    threads: int = 1,
    limit: int = 0,
    init: str | None = None,
    lr: float = 4e-3,
    hand_input: int = D.HAND_INPUT,
    hand_window: int = HAND_TRAIN,
    sat_max: float | None = HAND_SAT_MAX,
    hue_deg: float = HAND_HUE_DEG,
    skin: tuple[float, float] | None = None,
    hand_head: str = "conv",
    groups: float = HUMAN_GROUPS,
    log: Callable[[str], None] = logger.info,
) -> dict:
    """Train the human and hand nets on the train split of ``data`` (comma-separated folders are joined);
    write human.onnx and hand.onnx into ``out``. ``sat_max``, ``hue_deg``: wider photometric jitter; ``skin``:
    half the samples see the person's skin times a gain from this range (reads the instance masks)."""
    fr = load_frames(data, ("train",), limit=limit, masks=skin is not None)
    log(f"loaded {len(fr.rgb)} training frames from {data}")
    outd = Path(out)
    info: dict[str, Any] = {}
    for kind in ("human", "hand"):
        if only and kind != only:
            continue
        info[kind] = train_net(
            kind,
            fr,
            outd / f"{kind}.onnx",
            epochs,
            seed + (0 if kind == "human" else 1),
            threads=threads,
            init=init,
            lr=lr,
            hand_input=hand_input,
            hand_window=hand_window,
            sat_max=sat_max,
            hue_deg=hue_deg,
            skin=skin,
            hand_head=hand_head,
            groups=groups,
            log=log,
        )
        (outd / f"{kind}.train.json").write_text(json.dumps({**info[kind], "data": str(data)}, indent=1))
    return info
