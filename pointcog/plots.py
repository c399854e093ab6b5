"""Figures of the evaluations (``pointcog eval ... --plots DIR``): PNG and SVG files drawn with matplotlib.

* direction: the error histogram and the cumulative share of frames under an error, one panel per hand-distance
  band (and all frames), one series per method, the thesis's Table 2.7 thresholds (10/20/30 deg) marked; the
  Table 2.8 sweep's mean error and shares under the thresholds when it was run;
* target: the success of every target method, one bar group per ray (estimated, true);
* detect: precision-recall curves at IoU 0.5 per class, one series per band (and all frames);
* recognition: a confusion matrix (true class against the memory's answer) per memory, mode and descriptor.

matplotlib is imported on first use with its non-interactive Agg backend, so nothing needs a display. The
files are reproducible: no dates in them, and the SVG ids come from a fixed salt. Every series is an artist
with the gid ``series-<name>``, so a test (or a reader of the SVG) can count them.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

FORMATS = ("png", "svg")
DPI = 110


def _plt() -> Any:
    """matplotlib.pyplot on the Agg backend, with settings that make the same figure give the same bytes."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    matplotlib.rcParams.update({"svg.hashsalt": "pointcog", "figure.dpi": DPI, "axes.grid": True, "grid.alpha": 0.3})
    return plt


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9+.-]+", "_", name).strip("_")


def _save(fig: Any, out: Path, name: str) -> list[Path]:
    """``out/name.png`` and ``out/name.svg``, without the date matplotlib would write in them."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in FORMATS:
        p = out / f"{name}.{fmt}"
        meta = {"Date": None} if fmt == "svg" else {"Software": None}
        fig.savefig(p, format=fmt, metadata=meta, bbox_inches="tight")
        paths.append(p)
    _plt().close(fig)
    return paths


def _gid_bars(bars: Any, name: str) -> None:
    """Name a bar series in the SVG: its first bar ``series-<name>``, the others ``bar-<name>-<k>``."""
    for k, patch in enumerate(bars.patches):
        patch.set_gid(f"series-{_slug(name)}" if k == 0 else f"bar-{_slug(name)}-{k}")


def _thresholds(ax: Any, thresholds: Sequence[float]) -> None:
    for t in thresholds:
        ax.axvline(t, color="0.35", linestyle=":", linewidth=1)
        ax.text(t, 0.01, f" {t:g}", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8, color="0.35")


def _panels(records: Sequence[Any]) -> list[tuple[str, list[Any]]]:
    """("all", every record), then one (band, its records) per band that has any."""
    bands = sorted(
        {r.band for r in records if r.band is not None},
        key=lambda b: ("close", "mid", "far").index(b) if b in ("close", "mid", "far") else 9,
    )
    return [("all", list(records))] + [(b, [r for r in records if r.band == b]) for b in bands]


def _errors(records: Sequence[Any], method: str) -> tuple[np.ndarray, int]:
    """The method's errors where it answered, and the number of frames (failures included)."""
    got = np.array([r.errors[method] for r in records if r.errors.get(method) is not None], dtype=np.float64)
    return got, len(records)


def direction_figures(
    records: Sequence[Any], summary: dict[str, Any], out: str | Path, thresholds: Sequence[float] = (10, 20, 30)
) -> list[Path]:
    """Histograms and cumulative curves of the direction errors per band and method; the sweep if it ran.
    ``records``: :class:`pointcog.evaluation.DirectionRecord`; ``summary``: ``eval_direction``'s."""
    plt, out = _plt(), Path(out)
    methods = list(summary["methods"])
    panels = _panels(records)
    paths: list[Path] = []
    hi = max([float(e) for r in records for m in methods if (e := r.errors.get(m)) is not None] + [max(thresholds) * 1.5])
    bins = np.linspace(0.0, min(hi * 1.05, 180.0), 37)
    for kind in ("hist", "cumulative"):
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False, sharey=kind == "cumulative")
        for ax, (band, recs) in zip(axes[0], panels):
            for m in methods:
                got, n = _errors(recs, m)
                if kind == "hist":
                    _, _, patches = ax.hist(got, bins=bins, histtype="step", linewidth=1.4, label=m)
                    patches[0].set_gid(f"series-{_slug(m)}")
                else:
                    x = np.sort(got)
                    y = np.arange(1, len(x) + 1) / max(n, 1)  # failures never reach: the curve tops out below 1
                    (line,) = ax.step(
                        np.r_[0.0, x, bins[-1]], np.r_[0.0, y, y[-1] if len(y) else 0.0], where="post", linewidth=1.4, label=m
                    )
                    line.set_gid(f"series-{_slug(m)}")
            _thresholds(ax, thresholds)
            ax.set_title(f"{band} ({len(recs)} frames)", fontsize=10)
            ax.set_xlabel("direction error (deg)")
            ax.set_xlim(0, bins[-1])
        axes[0][0].set_ylabel("frames" if kind == "hist" else "share of frames under the error")
        axes[0][-1].legend(fontsize=8, loc="best")
        fig.suptitle(
            f"pointing direction error ({summary.get('boxes', 'truth')} boxes); thesis Table 2.7 thresholds dotted", fontsize=11, y=1.04
        )
        paths += _save(fig, out, f"direction_{kind}")
    if summary.get("sweep"):
        paths += _sweep_figure(summary["sweep"], thresholds, out)
    return paths


def _sweep_figure(sweep: dict[str, Any], thresholds: Sequence[float], out: Path) -> list[Path]:
    """Table 2.8: per parameter set, the mean error and the shares under the thresholds."""
    plt = _plt()
    names = list(sweep)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    y = np.arange(len(names))
    bars = a1.barh(y, [sweep[k]["mean_deg"] or 0.0 for k in names], color="#4a7fc1")
    _gid_bars(bars, "mean")
    a1.set_yticks(y, [k.replace("thesis", "") for k in names], fontsize=8)
    a1.set_xlabel("mean error (deg)")
    w = 0.8 / len(thresholds)
    for i, t in enumerate(thresholds):
        b = a2.barh(
            y + (i - (len(thresholds) - 1) / 2) * w, [100 * (sweep[k][f"under_{t}"] or 0.0) for k in names], height=w, label=f"< {t:g} deg"
        )
        _gid_bars(b, f"under_{t:g}")
    a2.set_yticks(y, [""] * len(names))
    a2.set_xlabel("frames under the threshold (%)")
    a2.set_xlim(0, 100)
    a2.legend(fontsize=8)
    fig.suptitle("thesis parameter sweep (Table 2.8), (N1, sigma1; N2, sigma2)", fontsize=11)
    return _save(fig, out, "direction_sweep")


def target_figure(runs: Sequence[dict[str, Any]], out: str | Path) -> list[Path]:
    """Success of every target method, a bar per ray the evaluation ran (``eval_target``'s results)."""
    plt = _plt()
    methods = list(runs[0]["methods"]) if runs else []
    fig, ax = plt.subplots(figsize=(max(4.0, 1.3 * len(methods) + 1.5), 3.6))
    x = np.arange(len(methods))
    w = 0.8 / max(len(runs), 1)
    for i, res in enumerate(runs):
        vals = [100 * (res["methods"][m]["success"] or 0.0) for m in methods]
        b = ax.bar(x + (i - (len(runs) - 1) / 2) * w, vals, width=w, label=f"{res['ray']} ray (n = {res['n']})")
        _gid_bars(b, res["ray"])
        ax.bar_label(b, fmt="%.1f", fontsize=7)
    ax.set_xticks(x, methods)
    ax.set_ylim(0, 105)
    ax.set_ylabel("target chosen correctly (%)")
    ax.set_title("target selection per method (thesis Tables 3.1-3.2)", fontsize=11)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, Path(out), "target_success")


def detection_figure(res: dict[str, Any], out: str | Path) -> list[Path]:
    """Precision-recall at IoU 0.5 per class (a panel each), one series per band and all frames; needs
    ``pointcog.detect.evaluate(..., curves=True)``'s ``pr50``."""
    if "pr50" not in res:
        raise ValueError("detection_figure needs the evaluation's precision-recall curves: evaluate(..., curves=True)")
    plt = _plt()
    recall = np.linspace(0.0, 1.0, 101)
    classes = list(res["pr50"])
    fig, axes = plt.subplots(1, len(classes), figsize=(4.4 * len(classes), 3.8), squeeze=False)
    for ax, cls in zip(axes[0], classes):
        order = {"all": 0, "close": 1, "mid": 2, "far": 3}
        for group, prec in sorted(res["pr50"][cls].items(), key=lambda kv: (order.get(kv[0], 9), kv[0])):
            if prec is None:
                continue
            ap = float(np.mean(prec))
            (line,) = ax.plot(recall, prec, linewidth=2.2 if group == "all" else 1.3, label=f"{group} (AP50 {100 * ap:.1f}%)")
            line.set_gid(f"series-{_slug(cls)}-{_slug(group)}")
        ax.set_title(cls, fontsize=10)
        ax.set_xlabel("recall")
        ax.set_xlim(0, 1.0)
        ax.set_ylim(0, 1.02)
        ax.legend(fontsize=8, loc="lower left")
    axes[0][0].set_ylabel("precision")
    fig.suptitle(f"detector precision-recall at IoU 0.5 ({res['n_frames']} frames)", fontsize=11)
    return _save(fig, Path(out), "detect_pr")


def confusion_figure(conf: dict[str, Any], title: str, out: str | Path, name: str) -> list[Path]:
    """One confusion matrix (``pointcog.recognition_eval.confusion``): counts, rows normalised for the colour."""
    plt = _plt()
    counts = np.asarray(conf["counts"], dtype=float)
    rows = counts.sum(axis=1, keepdims=True)
    share = np.divide(counts, rows, out=np.zeros_like(counts), where=rows > 0)
    fig, ax = plt.subplots(figsize=(1.0 + 0.8 * len(conf["answers"]), 1.0 + 0.6 * len(conf["truth"])))
    im = ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
    im.set_gid("series-confusion")
    for (i, j), v in np.ndenumerate(counts):
        ax.text(j, i, f"{v:.0f}", ha="center", va="center", fontsize=9, color="white" if share[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(conf["answers"])), conf["answers"], rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(conf["truth"])), conf["truth"], fontsize=8)
    ax.set_xlabel("memory's answer")
    ax.set_ylabel("true class")
    ax.grid(False)
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.05, label="share of the row")
    return _save(fig, Path(out), name)


def recognition_figures(res: dict[str, Any], out: str | Path) -> list[Path]:
    """A confusion matrix per memory, mode and descriptor of ``sim.eval.recognition.evaluate_suite``'s result."""
    paths: list[Path] = []
    for mem, mres in res["memories"].items():
        for mode, by in mres["modes"].items():
            for method, r in by.items():
                if "confusion" in r:
                    paths += confusion_figure(
                        r["confusion"],
                        f"recognition in new scenes: memory {mem}, {mode}, {method}",
                        out,
                        f"recognition_confusion_{_slug(mem)}_{_slug(mode)}_{_slug(method)}",
                    )
    return paths
