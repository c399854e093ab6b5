"""The objects' memory: a class tree with nu-SVMs at its inner nodes (thesis 4.3.3-4.3.4).

Classes are learned from N_s views (descriptor vectors) each, as one leaf (nu = 0.1)
or as N_c = 3 sub-class leaves, the class's canonical views, found by Ward
clustering of its views (nu = 0.05). The tree over all leaves is the single-linkage
(SLINK) dendrogram of the leaves' mean feature vectors; every inner node holds a
nu-SVM (``NuSVC(probability=True)``) choosing between its two children. Recognition
walks down from the root to the child with the highest response while that response
is at least tau_r (Eq. 4.7), else "unrecognised". In sub-class mode the walk stops at
the first node whose leaves all belong to one class (its sub-class SVMs only split
views of the same class, and their near-0.5 responses would otherwise reject it).

Features: the descriptor goes through ``transform`` (sqrt by default: the DSA's
squared norms become amplitudes, histograms get the Hellinger map), then each node
standardises with the mean/std of its own training data, so a node whose children
did not change keeps its classifier when a class is added (only changed nodes are
retrained); the tree itself is built on features standardised with the statistics
of all stored views.

Additions beyond the thesis: ``decision="knn"`` (``MemoryConfig.ours()``) picks the class
nearest in its k nearest views instead of walking the tree, then applies the novelty test below.
``novelty="knn"``: an SVM over children always picks
one, and with a single class in memory there is nothing to choose, so unknown
objects would be recognised. At the leaf reached, the descriptor must also lie
within the views of that leaf's class: its mean distance to the k nearest class
views (globally standardised features) must not exceed ``novelty_factor`` times the
``novelty_quantile`` of the same leave-one-out distance among the class's own views.
``novelty="none"`` keeps the thesis rule alone.

Files: ``save("m")`` writes ``m.json`` (version, config, classes, tree) and ``m.npz``
(the views, no pickle); ``load`` checks both and retrains the classifiers
deterministically (fixed ``random_state``); any problem raises
:class:`MemoryFileError` naming the file. Both files are read within bounds (regular files only,
``MAX_JSON_BYTES``, ``MAX_NPZ_BYTES``; every stored array's declared size is checked against the
description before it is inflated, so a zip bomb is refused unread); ``load(path, descriptor_length=D)``
also refuses a memory of another descriptor length than the caller's.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import cdist
from sklearn.svm import NuSVC

from pointcog.errors import PointcogError
from pointcog.files import MiB, atomic_write_all, read_limited
from pointcog.stage import StageResult, Stopwatch

FORMAT = "pointcog-objects-memory"
VERSION = 1
MODES = ("one-leaf", "sub-class")
MAX_JSON_BYTES = 64 * MiB  # memory.json (the description: config, classes, tree)
MAX_NPZ_BYTES = 512 * MiB  # memory.npz as stored, and all its arrays inflated together
IN_PROCESS = "<memory>"  # MemoryFileError's file for a memory that was not loaded from a file


class MemoryFileError(PointcogError, ValueError):
    """A memory file is missing, corrupt, truncated or inconsistent, or views do not fit the memory
    (``file`` is then the file it was loaded from, or ``<memory>``)."""

    def __init__(self, file: str | Path, problem: str) -> None:
        self.file, self.problem = str(file), problem
        super().__init__(f"{file}: {problem}")


@dataclass(frozen=True)
class MemoryConfig:
    tau_r: float = 0.7  # Eq. 4.7
    nu: float = 0.1  # one-leaf classes
    nu_sub: float = 0.05  # sub-class leaves
    n_sub: int = 3  # N_c
    mode: str = "one-leaf"  # or "sub-class"
    novelty: str = "knn"  # "knn" (addition, see module docstring) or "none" (thesis rule only)
    novelty_k: int = 3
    novelty_quantile: float = 0.9
    novelty_factor: float = 2.0  # benchmarks/recognition_views.py: 1.5 rejects known views, 2.5 lets unknowns in
    transform: str = "sqrt"  # "sqrt", "log" or "none", before standardisation
    random_state: int = 0
    # "tree": the thesis's walk down the SVM tree (Eq. 4.7), then the novelty test at the leaf.
    # "knn" (addition): the class with the smallest mean distance from its novelty_k nearest views
    # (globally standardised features), accepted when that distance passes the class's novelty test;
    # the tree is still built (and drawn) but not asked.
    decision: str = "tree"

    @classmethod
    def ours(cls, **kw) -> MemoryConfig:
        """Our best setting on the recognition suite: nearest-class decision, looser novelty factor."""
        kw.setdefault("decision", "knn")
        kw.setdefault("novelty_factor", 3.0)
        return cls(**kw)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"MemoryConfig.mode must be one of {MODES}, got {self.mode!r}")
        if self.novelty not in ("knn", "none"):
            raise ValueError(f"MemoryConfig.novelty must be 'knn' or 'none', got {self.novelty!r}")
        if self.transform not in ("sqrt", "log", "none"):
            raise ValueError(f"MemoryConfig.transform must be 'sqrt', 'log' or 'none', got {self.transform!r}")
        if self.decision not in ("tree", "knn"):
            raise ValueError(f"MemoryConfig.decision must be 'tree' or 'knn', got {self.decision!r}")
        if self.decision == "knn" and self.novelty != "knn":
            raise ValueError("MemoryConfig.decision='knn' needs novelty='knn'")
        if not (0 < self.nu <= 1 and 0 < self.nu_sub <= 1 and 0 <= self.tau_r <= 1 and self.n_sub >= 1):
            raise ValueError(f"MemoryConfig out of range: {self}")
        if isinstance(self.novelty_k, bool) or not isinstance(self.novelty_k, int) or self.novelty_k < 1:
            raise ValueError(f"MemoryConfig.novelty_k must be an integer >= 1 (views averaged), got {self.novelty_k!r}")
        for name in ("novelty_factor", "novelty_quantile"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"MemoryConfig.{name} must be a finite number, got {v!r}")
        if self.novelty_factor <= 0:
            raise ValueError(
                f"MemoryConfig.novelty_factor must be > 0 (a multiple of the class's own spread; "
                f"the default is 2.0), got {self.novelty_factor!r}"
            )
        if not 0 <= self.novelty_quantile <= 1:
            raise ValueError(f"MemoryConfig.novelty_quantile must be in [0, 1], got {self.novelty_quantile!r}")


@dataclass(frozen=True, kw_only=True)
class Recognition(StageResult):
    class_id: int | None = None
    name: str | None = None
    confidence: float = 0.0  # the weakest classifier response on the path (1.0 with one leaf)
    path: tuple[int, ...] = ()  # node ids from the root


@dataclass(frozen=True)
class ClassInfo:
    id: int
    name: str | None
    n_views: int


def _features(X: np.ndarray, transform: str) -> np.ndarray:
    if transform == "sqrt":
        return np.sqrt(np.maximum(X, 0.0))
    if transform == "log":
        return np.log(np.maximum(X, 0.0) + 1e-9)
    return X


def spread(X: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """Per-feature standard deviations of the rows ``X`` for standardising, none of them (numerically) zero.

    A feature that never varied among the stored views (a pair-distance or height bin past every learned
    object's size) would otherwise be divided by 1e-9: one descriptor with a value there (a larger object,
    a stray point) lay 1e8-1e9 away from every class, whatever its other features said. Such a feature
    gets the median spread of the features that did vary instead: a value there counts like a typical
    feature's change, still far for an object outside the learned sizes."""
    std = X.std(axis=0)
    flat = std <= 1e-9 + 1e-6 * np.abs(mean)
    typical = float(np.median(std[~flat])) if (~flat).any() else 1.0
    return np.where(flat, max(typical, 1e-9), std)


class _Node:
    """A trained inner node: node-local standardisation + a binary nu-SVM."""

    def __init__(self, Xa: np.ndarray, Xb: np.ndarray, nu: float, seed: int) -> None:
        X = np.vstack([Xa, Xb])
        y = np.r_[np.zeros(len(Xa), int), np.ones(len(Xb), int)]
        self.mean = X.mean(axis=0)
        self.std = spread(X, self.mean)
        Z = (X - self.mean) / self.std
        nu = min(nu, 0.9 * 2 * min(len(Xa), len(Xb)) / len(X))  # nu-SVM feasibility bound
        self.platt = True
        for _ in range(8):
            try:
                with warnings.catch_warnings():  # sklearn 1.9 deprecates probability=True (the thesis's Platt responses)
                    warnings.simplefilter("ignore", FutureWarning)
                    self.svm = NuSVC(nu=nu, kernel="rbf", gamma="scale", probability=True, random_state=seed).fit(Z, y)
                break
            except ValueError:  # infeasible in a Platt cross-validation fold: shrink nu
                nu *= 0.5
        else:  # too few views for Platt's internal cross-validation (e.g. 2 per side): a fixed sigmoid
            self.platt = False
            nu = min(0.5, 0.9 * 2 * min(len(Xa), len(Xb)) / len(X))
            try:
                self.svm = NuSVC(nu=nu, kernel="rbf", gamma="scale", random_state=seed).fit(Z, y)
            except ValueError:  # the two sides cannot be told apart (identical views): no decision
                self.svm = None

    def proba(self, f: np.ndarray) -> np.ndarray:
        z = ((f - self.mean) / self.std)[None]
        if self.svm is None:
            return np.array([0.5, 0.5])
        if self.platt:
            return self.svm.predict_proba(z)[0]
        p1 = 1.0 / (1.0 + np.exp(-2.0 * float(self.svm.decision_function(z)[0])))
        return np.array([1.0 - p1, p1])


class ObjectsMemory:
    """The robot's memory of object classes (thesis Figure 4.2)."""

    def __init__(self, config: MemoryConfig = MemoryConfig()) -> None:
        self.config = config
        self._views: dict[int, np.ndarray] = {}  # class id -> (Ns, D) raw descriptors
        self._names: dict[int, str | None] = {}
        self._leaves: list[tuple[int, np.ndarray]] = []  # (class id, view indices)
        self._children: dict[int, tuple[int, int]] = {}  # inner node id -> child ids
        self._root: int | None = None
        self._cache: dict[tuple, _Node] = {}  # children's leaf sets -> trained node
        self._nodes: dict[int, _Node] = {}
        self._pure: dict[int, int] = {}  # inner node -> its only class
        self._next_id = 0
        self.retrained = 0  # nodes trained by the last learn/load (for tests and benchmarks)
        self.source = IN_PROCESS  # the file it was loaded from, for errors

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int | None:
        return next(iter(self._views.values())).shape[1] if self._views else None

    @property
    def n_classes(self) -> int:
        return len(self._views)

    @property
    def classes(self) -> tuple[ClassInfo, ...]:
        return tuple(ClassInfo(c, self._names[c], len(v)) for c, v in self._views.items())

    @property
    def tree(self) -> dict[str, Any]:
        """{"root", "nodes": [{"id", "children"}], "leaves": [{"id", "class_id", "name", "views"}]}."""
        return {
            "root": self._root,
            "nodes": [{"id": n, "children": list(ch)} for n, ch in sorted(self._children.items())],
            "leaves": [{"id": i, "class_id": c, "name": self._names[c], "views": v.tolist()} for i, (c, v) in enumerate(self._leaves)],
        }

    # ------------------------------------------------------------------ learning
    def learn(self, descriptors: np.ndarray, name: str | None = None) -> int:
        """Add a class from its (Ns, D) views; rebuild the tree, retrain changed nodes; return its id."""
        X = np.asarray(descriptors, dtype=np.float64)
        if X.ndim != 2 or len(X) < 2 or not np.all(np.isfinite(X)):
            raise ValueError(f"learn needs an (Ns >= 2, D) finite array, got shape {X.shape}")
        self._check_length(X.shape[1], "learn")
        cid = self._next_id
        self._next_id += 1
        self._views[cid], self._names[cid] = X, name
        self._refresh_stats()
        if self.config.mode == "sub-class" and len(X) > self.config.n_sub:
            Z = self._standard(X)
            labels = fcluster(linkage(Z, method="ward"), t=self.config.n_sub, criterion="maxclust")
            for lab in np.unique(labels):
                self._leaves.append((cid, np.flatnonzero(labels == lab)))
        else:
            self._leaves.append((cid, np.arange(len(X))))
        self._build_tree()
        self._train()
        return cid

    def add_views(self, class_id: int, descriptors: np.ndarray) -> None:
        """Add (n, D) views to a learned class (a teacher's correction); a sub-class view joins the
        sub-class leaf with the nearest mean; the tree is rebuilt and changed nodes retrained."""
        if class_id not in self._views:
            raise KeyError(f"no class {class_id} in memory")
        X = np.asarray(descriptors, dtype=np.float64)
        if X.ndim == 1:  # one view
            X = X[None]
        if X.ndim != 2 or len(X) == 0:
            raise ValueError(f"add_views needs an (n, {self.dim}) array of views, got shape {X.shape}")
        self._check_length(X.shape[1], "add_views")  # before anything is reshaped or stored
        if not np.all(np.isfinite(X)):
            raise ValueError(f"add_views needs finite (n, {self.dim}) descriptors, got non-finite values")
        old = self._views[class_id]
        self._views[class_id] = np.vstack([old, X])
        new_idx = np.arange(len(old), len(old) + len(X))
        leaves = [k for k, (c, _) in enumerate(self._leaves) if c == class_id]
        if len(leaves) == 1:
            c, idx = self._leaves[leaves[0]]
            self._leaves[leaves[0]] = (c, np.r_[idx, new_idx])
        else:
            Z = self._standard(X)
            means = np.array([self._std_views[class_id][self._leaves[k][1]].mean(axis=0) for k in leaves])
            near = np.argmin(cdist(Z, means), axis=1)
            for j, k in enumerate(leaves):
                c, idx = self._leaves[k]
                self._leaves[k] = (c, np.r_[idx, new_idx[near == j]])
        self._refresh_stats()
        self._build_tree()
        self._train()

    def _check_length(self, n: int, what: str) -> None:
        """MemoryFileError unless views of length ``n`` fit this memory."""
        if self.dim is not None and n != self.dim:
            raise MemoryFileError(
                self.source,
                f"{what}: descriptor length {n} does not match the memory's {self.dim}; "
                "give views from the descriptor this memory was built with",
            )

    def _refresh_stats(self) -> None:
        F = _features(np.vstack(list(self._views.values())), self.config.transform)
        self._mean = F.mean(axis=0)
        self._std = spread(F, self._mean)
        self._calibrate()

    def _standard(self, X: np.ndarray) -> np.ndarray:
        return (_features(X, self.config.transform) - self._mean) / self._std

    def _calibrate(self) -> None:
        """Per class: standardised views and the novelty threshold (leave-one-out kNN distance)."""
        cfg = self.config
        self._std_views: dict[int, np.ndarray] = {}
        self._threshold: dict[int, float] = {}
        for c, X in self._views.items():
            Z = self._standard(X)
            self._std_views[c] = Z
            k = min(cfg.novelty_k, len(Z) - 1)
            D = cdist(Z, Z)
            np.fill_diagonal(D, np.inf)
            loo = np.sort(D, axis=1)[:, :k].mean(axis=1)
            self._threshold[c] = cfg.novelty_factor * float(np.quantile(loo, cfg.novelty_quantile))

    def _build_tree(self) -> None:
        """SLINK over the leaves' mean standardised features; scipy's node numbering (leaves 0..L-1)."""
        L = len(self._leaves)
        self._children = {}
        if L == 1:
            self._root = 0
            return
        reps = np.array([self._std_views[c][idx].mean(axis=0) for c, idx in self._leaves])
        Z = linkage(reps, method="single")
        for i, (a, b, _, _) in enumerate(Z):
            self._children[L + i] = (int(a), int(b))
        self._root = 2 * L - 2

    def _leaf_sets(self, node: int) -> frozenset[int]:
        if node not in self._children:
            return frozenset([node])
        a, b = self._children[node]
        return self._leaf_sets(a) | self._leaf_sets(b)

    def _train(self) -> None:
        """(Re)train inner nodes; a node whose children hold the same leaves reuses its classifier."""
        cfg = self.config
        nu = cfg.nu_sub if cfg.mode == "sub-class" else cfg.nu
        self._nodes, self.retrained = {}, 0
        cache: dict[tuple, _Node] = {}
        for node, (a, b) in self._children.items():
            sa, sb = self._leaf_sets(a), self._leaf_sets(b)
            key = (
                tuple((i, len(self._leaves[i][1])) for i in sorted(sa)),
                tuple((i, len(self._leaves[i][1])) for i in sorted(sb)),
                nu,
            )  # views added -> retrain
            if key not in self._cache:
                Xa = np.vstack([self._leaf_features(i) for i in sorted(sa)])
                Xb = np.vstack([self._leaf_features(i) for i in sorted(sb)])
                self._cache[key] = _Node(Xa, Xb, nu, cfg.random_state)
                self.retrained += 1
            cache[key] = self._nodes[node] = self._cache[key]
        self._cache = cache
        # a subtree whose leaves are all sub-classes of one class decides that class: the walk stops
        # there (splitting a class's canonical views further cannot change the answer)
        owners = {n: {self._leaves[i][0] for i in self._leaf_sets(n)} for n in self._children}
        self._pure = {n: next(iter(c)) for n, c in owners.items() if len(c) == 1}

    def _leaf_features(self, leaf: int) -> np.ndarray:
        c, idx = self._leaves[leaf]
        return _features(self._views[c][idx], self.config.transform)

    # ------------------------------------------------------------------ recognition
    def recognize(self, descriptor: np.ndarray) -> Recognition:
        """Walk down from the root (Eq. 4.7), then the novelty test at the leaf; never raises."""
        with Stopwatch() as sw:
            out = self._recognize(np.asarray(descriptor, dtype=np.float64).ravel())
        return dataclasses.replace(out, ms=sw.ms)

    def _recognize(self, x: np.ndarray) -> Recognition:
        if self._root is None:
            return Recognition(found=False, reason="memory is empty")
        if x.shape != (self.dim,) or not np.all(np.isfinite(x)):
            return Recognition(found=False, reason=f"descriptor must be {self.dim} finite values, got {x.shape}")
        f = _features(x, self.config.transform)
        if self.config.decision == "knn":
            z = (f - self._mean) / self._std
            best, best_d = None, np.inf
            for c, Zc in self._std_views.items():
                k = max(1, min(self.config.novelty_k, len(Zc) - 1))
                d = float(np.sort(np.sqrt(((Zc - z) ** 2).sum(axis=1)))[:k].mean())
                if d < best_d:
                    best, best_d = c, d
            assert best is not None  # a trained memory has views of every class, at finite distances
            if best_d > self._threshold[best]:
                return Recognition(
                    found=False,
                    reason=f"unrecognised: novel (nearest class {best}, distance {best_d:.2f} > {self._threshold[best]:.2f})",
                    confidence=0.0,
                )
            leaf = next(i for i, (c, _) in enumerate(self._leaves) if c == best)
            return Recognition(
                found=True,
                class_id=best,
                name=self._names[best],
                confidence=float(1.0 - best_d / max(self._threshold[best], 1e-12)),
                path=(leaf,),
            )
        node, path, conf = self._root, [self._root], 1.0
        while node in self._children and node not in self._pure:
            p = self._nodes[node].proba(f)
            best = int(np.argmax(p))
            if p[best] < self.config.tau_r:
                return Recognition(
                    found=False,
                    reason=f"unrecognised: best response {p[best]:.2f} < tau_r at node {node}",
                    confidence=float(p[best]),
                    path=tuple(path),
                )
            conf = min(conf, float(p[best]))
            node = self._children[node][best]
            path.append(node)
        cid = self._pure[node] if node in self._pure else self._leaves[node][0]
        if self.config.novelty == "knn":
            z = (f - self._mean) / self._std
            Zc = self._std_views[cid]
            k = min(self.config.novelty_k, len(Zc) - 1)
            d = float(np.sort(np.sqrt(((Zc - z) ** 2).sum(axis=1)))[: max(k, 1)].mean())
            if d > self._threshold[cid]:
                return Recognition(
                    found=False,
                    reason=f"unrecognised: novel at leaf {node} (distance {d:.2f} > {self._threshold[cid]:.2f})",
                    confidence=conf,
                    path=tuple(path),
                )
        return Recognition(found=True, class_id=cid, name=self._names[cid], confidence=conf, path=tuple(path))

    # ------------------------------------------------------------------ pictures
    def to_dot(self) -> str:
        lines = ["digraph memory {", "  node [shape=box];"]
        for i, (c, idx) in enumerate(self._leaves):
            lines.append(f'  n{i} [label="{self._names[c] or f"class {c}"} ({len(idx)})"];')
        for n, (a, b) in sorted(self._children.items()):
            lines += [f'  n{n} [shape=circle, label="{n}"];', f"  n{n} -> n{a};", f"  n{n} -> n{b};"]
        return "\n".join(lines + ["}"])

    def tree_svg(self, width: int = 640, height: int = 320) -> str:
        """The tree as an SVG string (like the thesis's Figure 4.2): leaves along the bottom."""
        if self._root is None:
            return f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}"/>'
        root = self._root
        order = sorted(self._leaf_sets(root), key=lambda i: self._dfs(root).index(i))
        L = len(order)
        depth: dict[int, int] = {}

        def level(n: int) -> int:
            depth[n] = 0 if n not in self._children else 1 + max(level(c) for c in self._children[n])
            return depth[n]

        top = max(level(self._root), 1)
        pos = {leaf: ((k + 0.5) * width / L, height - 30.0) for k, leaf in enumerate(order)}
        for n in sorted(self._children, key=lambda n: depth[n]):
            a, b = self._children[n]
            pos[n] = ((pos[a][0] + pos[b][0]) / 2, height - 30.0 - depth[n] * (height - 60.0) / top)
        out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-size="10">']
        for n, (a, b) in self._children.items():
            for c in (a, b):
                out.append(f'<line x1="{pos[n][0]:.1f}" y1="{pos[n][1]:.1f}" x2="{pos[c][0]:.1f}" y2="{pos[c][1]:.1f}" stroke="black"/>')
            out.append(f'<circle cx="{pos[n][0]:.1f}" cy="{pos[n][1]:.1f}" r="4" fill="gray"/>')
        for leaf in order:
            c = self._leaves[leaf][0]
            label = (self._names[c] or f"class {c}").replace("&", "&amp;").replace("<", "&lt;")
            x, y = pos[leaf]
            out.append(f'<rect x="{x - 4:.1f}" y="{y - 4:.1f}" width="8" height="8" fill="steelblue"/>')
            out.append(f'<text x="{x:.1f}" y="{y + 16:.1f}" text-anchor="middle">{label}</text>')
        return "\n".join(out + ["</svg>"])

    def _dfs(self, n: int) -> list[int]:
        return [n] if n not in self._children else [m for c in self._children[n] for m in self._dfs(c)]

    # ------------------------------------------------------------------ files
    @staticmethod
    def _paths(path: str | Path) -> tuple[Path, Path]:
        p = Path(path)
        base = p.with_suffix("") if p.suffix in (".json", ".npz") else p
        return base.with_name(base.name + ".json"), base.with_name(base.name + ".npz")

    def save(self, path: str | Path) -> None:
        """Write ``<path>.json`` and ``<path>.npz`` (a .json/.npz suffix on ``path`` is dropped), renamed into place
        together once both are written (a full disk leaves the earlier memory whole, or none); OSError names the file."""
        jpath, npath = self._paths(path)
        doc: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "config": dataclasses.asdict(self.config),
            "descriptor_length": self.dim,
            "next_id": self._next_id,
            "classes": [{"id": c.id, "name": c.name, "n_views": c.n_views} for c in self.classes],
            "tree": {k: v for k, v in self.tree.items()},
        }
        for leaf in doc["tree"]["leaves"]:
            leaf.pop("name")
        views = io.BytesIO()
        arrays: dict[str, Any] = {f"class_{c}": v for c, v in self._views.items()}
        np.savez(views, **arrays)
        atomic_write_all({npath: views.getvalue(), jpath: json.dumps(doc, indent=1).encode()})

    @classmethod
    def load(cls, path: str | Path, descriptor_length: int | None = None) -> ObjectsMemory:
        """Read a memory written by :meth:`save`; raises MemoryFileError naming the bad file.

        ``descriptor_length``: the length of the caller's descriptors; a memory of another length
        is refused (its views could never be compared with the caller's)."""
        jpath, npath = cls._paths(path)
        try:
            doc = json.loads(read_limited(jpath, MAX_JSON_BYTES).decode("utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise MemoryFileError(jpath, f"cannot read the memory description: {e}") from None
        except RecursionError:
            raise MemoryFileError(jpath, "cannot read the memory description: nested too deeply") from None
        try:
            mem = cls._from_doc(doc, jpath, npath, descriptor_length)
        except MemoryFileError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as e:
            raise MemoryFileError(jpath, f"malformed memory description: {type(e).__name__}: {str(e)[:200]}") from None
        mem.source = str(jpath)
        return mem

    @classmethod
    def _from_doc(cls, doc: Any, jpath: Path, npath: Path, expected_length: int | None = None) -> ObjectsMemory:
        def bad(problem: str, file: Path = jpath) -> MemoryFileError:
            return MemoryFileError(file, problem)

        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise bad(f"not a {FORMAT} file")
        if doc.get("version") != VERSION:
            raise bad(f"version {doc.get('version')!r} is not the supported version {VERSION}")
        if not isinstance(doc.get("config"), dict):
            raise bad("field 'config' must be a mapping of MemoryConfig fields")
        mem = cls(MemoryConfig(**doc["config"]))
        dim = doc["descriptor_length"]
        classes = doc["classes"]
        if not isinstance(classes, list) or not all(isinstance(c, dict) for c in classes):
            raise bad("field 'classes' must be a list of {id, name, n_views}")
        if classes and (isinstance(dim, bool) or not isinstance(dim, int) or dim < 1):
            raise bad(f"descriptor_length must be a positive integer, got {str(dim)[:40]}")
        if expected_length is not None and classes and dim != expected_length:
            raise bad(
                f"the memory holds descriptors of length {dim}, this pipeline's are {expected_length} long; "
                "give a memory learned with the same descriptor"
            )
        shapes = {}
        for c in classes:
            cid, n = c["id"], c["n_views"]
            for what, v in (("id", cid), ("n_views", n)):
                if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**31:
                    raise bad(f"class {what} must be an integer in [0, 2**31), got {str(v)[:40]}")
            if c["name"] is not None and not isinstance(c["name"], str):
                raise bad(f"class {cid}'s name must be a string or null, got {type(c['name']).__name__}")
            shapes[f"class_{cid}"] = (n, dim)
        arrays = _read_views(npath, shapes)
        for c in classes:
            cid, key = c["id"], f"class_{c['id']}"
            X = arrays[key]
            if not np.all(np.isfinite(X)):
                raise bad(f"{key} holds non-finite values", npath)
            mem._views[cid], mem._names[cid] = X, c["name"]
        if not mem._views:
            return mem
        mem._next_id = max(int(doc["next_id"]), max(mem._views) + 1)
        tree = doc["tree"]
        covered: dict[int, set[int]] = {c: set() for c in mem._views}
        for i, leaf in enumerate(tree["leaves"]):
            if leaf["id"] != i:
                raise bad(f"tree leaf {i} has id {leaf['id']}")
            c = int(leaf["class_id"])
            if c not in mem._views:
                raise bad(f"tree leaf {i} references missing class {c}")
            idx = np.asarray(leaf["views"], dtype=np.int64)
            if idx.size == 0 or idx.min() < 0 or idx.max() >= len(mem._views[c]):
                raise bad(f"tree leaf {i} references views outside class {c}'s {len(mem._views[c])}")
            covered[c] |= set(idx.tolist())
            mem._leaves.append((c, idx))
        for c, s in covered.items():
            if not s:
                raise bad(f"class {c} has no leaf in the tree")
        L = len(mem._leaves)
        for node in tree["nodes"]:
            a, b = (int(v) for v in node["children"])
            mem._children[int(node["id"])] = (a, b)
        root = int(tree["root"])
        seen: list[int] = []
        visited: set[int] = set()
        stack = [root]
        while stack:
            n = stack.pop()
            if n in visited:  # a node reached twice: a cycle or a shared subtree, never a tree
                raise bad(f"tree is not a single tree over all leaves: node {n} is reached twice (a cycle?)")
            visited.add(n)
            seen.append(n)
            if n in mem._children:
                stack.extend(mem._children[n])
            elif not 0 <= n < L:
                raise bad(f"tree node {n} is neither an inner node nor a leaf")
        if sorted(seen) != sorted(set(seen)) or sorted(n for n in seen if n < L) != list(range(L)) or len(seen) != L + len(mem._children):
            raise bad("tree is not a single tree over all leaves")
        mem._root = root
        mem._refresh_stats()
        mem._train()
        return mem


_NPY_HEADERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}


def _read_views(npath: Path, shapes: dict[str, tuple[int, int]]) -> dict[str, np.ndarray]:
    """The arrays ``shapes`` names from ``npath``, each checked (declared zip size and .npy header)
    against its expected shape before its data is read; MemoryFileError naming the file otherwise."""

    def bad(problem: str) -> MemoryFileError:
        return MemoryFileError(npath, problem)

    budget = sum(8 * n * d for n, d in shapes.values())
    if budget > MAX_NPZ_BYTES:
        raise bad(f"the description asks for {budget} bytes of views, over the {MAX_NPZ_BYTES} allowed")
    try:
        raw = read_limited(npath, MAX_NPZ_BYTES)
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            members = {i.filename: i for i in z.infolist()}
            out = {}
            for key, (n, d) in shapes.items():
                info = members.get(key + ".npy")
                if info is None:
                    raise bad(f"class {key[len('class_') :]} has no views ({key})")
                if info.file_size > 8 * n * d + 4096:  # the .npy header is under 4 kB
                    raise bad(f"{key} inflates to {info.file_size} bytes; ({n}, {d}) float64 views take {8 * n * d}")
                with z.open(info) as f:
                    header = _NPY_HEADERS.get(np.lib.format.read_magic(f))
                    if header is None:
                        raise bad(f"{key} is not a .npy array of version 1.0 or 2.0")
                    shape, fortran, dtype = header(f)
                    if dtype.hasobject or dtype.kind not in "fiu" or dtype.itemsize > 8:
                        raise bad(f"{key} holds {dtype}, not numbers (pickles are refused)")
                    if shape != (n, d):
                        raise bad(f"{key} has shape {shape}, expected ({n}, {d}) (descriptor length {d})")
                    data = f.read(n * d * dtype.itemsize + 1)
                if len(data) != n * d * dtype.itemsize:
                    raise bad(f"{key} is truncated: {len(data)} of {n * d * dtype.itemsize} bytes")
                X = np.frombuffer(data, dtype=dtype).reshape((n, d), order="F" if fortran else "C")
                out[key] = X.astype(np.float64)
    except MemoryFileError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, RuntimeError) as e:
        raise bad(f"cannot read the stored views: {type(e).__name__}: {str(e)[:200]}") from None
    return out
