"""Build the body rig asset from Anny (needs the ``bodies`` extra: anny, torch).

Run by ``pointcog export-body``. The run-time rig (:mod:`sim.body.rig`) reads
only what this writes, with numpy: Anny and torch are never imported at run time.

What is exported, for one of Anny's own MakeHuman topologies (never ``smplx`` or
``smpl``):
- the template mesh, its faces, UVs and per-face part labels (Anny's body-part
  segmentation image, sampled at each face's UV centre);
- the phenotype model restricted to adults: the blend-weight table of Anny's
  phenotype interpolation (``phen_mask``, ``phen_projection``) and, for the
  vertices, a basis of the rest shapes adults reach (an SVD of sampled adults'
  offsets, truncated where it is exact to ``SHAPE_TOLERANCE_M``); bone heads and
  rest orientations keep Anny's own blendshapes;
- skinning weights (up to 9 bones a vertex) and the bone hierarchy.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

#: Topologies this command can export: Anny's own MakeHuman-based ones.
TOPOLOGIES = ("anny", "notoes", "notoes_collapse10pc")
#: Adults: Anny's age from its "young" anchor (2/3) to its "old" one (1).
ADULT_AGE = (2.0 / 3.0, 1.0)
#: The rest-shape basis keeps components until every sampled adult is reproduced to this (metres).
SHAPE_TOLERANCE_M = 1e-7
PHENOTYPES = ("gender", "age", "muscle", "weight", "height", "proportions")
ASSET_NAME = "anny_{topology}.npz"


def _sample_adults(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0.0, 1.0, (n, len(PHENOTYPES)))
    ph[:, 1] = rng.uniform(*ADULT_AGE, n)
    ph[: 2 ** len(PHENOTYPES)] = _corners()  # every corner of the box, so the span is reached
    return ph


def _corners() -> np.ndarray:
    k = len(PHENOTYPES)
    bits = (np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1
    lo = np.array([0.0, ADULT_AGE[0], 0, 0, 0, 0])
    hi = np.array([1.0, ADULT_AGE[1], 1, 1, 1, 1])
    return lo + bits * (hi - lo)


def _face_regions(model, seg_png: Path, seg_yaml: Path) -> tuple[np.ndarray, list[str]]:
    """Per-face part label from Anny's body-part segmentation image (sampled at the face's UV centre)."""
    import PIL.Image
    import yaml

    image = np.asarray(PIL.Image.open(seg_png).convert("RGB"))
    colors = yaml.safe_load(seg_yaml.read_text())["colors"]
    names = list(colors)
    uv = model.texture_coordinates.detach().numpy()[model.face_texture_coordinate_indices.detach().numpy()].mean(axis=1)
    h, w = image.shape[:2]
    u = np.clip(np.round(uv[:, 0] * w).astype(int), 0, w - 1)
    v = np.clip(np.round((1 - uv[:, 1]) * h).astype(int), 0, h - 1)
    rgb = image[v, u].astype(int)
    table = np.array([colors[n] for n in names])
    dist = np.abs(rgb[:, None, :] - table[None]).sum(axis=2)
    return dist.argmin(axis=1).astype(np.uint8), names


def export(out_dir: Path, topology: str = "anny", samples: int = 1500, seed: int = 0) -> dict:
    """Write ``anny_{topology}.npz`` and its manifest entry into ``out_dir``; return the entry."""
    if topology not in TOPOLOGIES:
        raise ValueError(f"topology {topology!r} is not one of Anny's MakeHuman topologies this exports: {TOPOLOGIES}")
    try:
        import anny
        import torch
    except ImportError as exc:
        raise ImportError("pointcog export-body needs the bodies extra: pip install -e '.[bodies]'") from exc
    from anny.paths import get_anny_root_dir

    t0 = time.perf_counter()
    torch.set_grad_enabled(False)
    model = anny.Anny(topology=topology, rig="anny")
    if list(model.phenotype_labels) != list(PHENOTYPES):
        raise RuntimeError(f"Anny's phenotype labels changed: {model.phenotype_labels} (expected {PHENOTYPES})")
    if model.bone_orientation != "cached" or model.rest_orientation_refiner is not None:
        raise RuntimeError("the exporter expects Anny's 'cached' bone orientations without a refiner")
    ph = torch.tensor(_sample_adults(samples, seed))
    empty = torch.zeros(samples, 0, dtype=ph.dtype)
    C = model._get_phenotype_blendshape_coefficients(ph, empty, empty).numpy()
    B = model.blendshapes.numpy().reshape(len(C[0]), -1)
    X = C @ B
    mean = X.mean(axis=0)
    _, S, Vt = np.linalg.svd(X - mean, full_matrices=False)
    rank = _exact_rank(X - mean, Vt)
    W = Vt[:rank]
    template = model.template_vertices.numpy()
    V = len(template)
    arrays = {
        "vertices_base": (template.reshape(-1) + mean).reshape(V, 3).astype(np.float32),
        "shape_map": (B @ W.T).astype(np.float32),  # (K, rank): blendshape coefficients -> basis coordinates
        "shape_offset": (mean @ W.T).astype(np.float32),
        "shape_basis": W.reshape(rank, V, 3).astype(np.float32),
        "phen_mask": model.stacked_phenotype_blend_shapes_mask.numpy().astype(np.uint8),
        "phen_projection": model.phenotype_blendshape_projection.numpy().astype(np.float64),
        "heads_template": model.template_bone_heads.numpy(),
        "heads_blend": model.bone_heads_blendshapes.numpy(),
        "orient_template": model.bone_template_orientation_matrices.numpy(),
        "orient_blend": model.bone_orientation_blendshapes.numpy(),
        "bone_parents": np.asarray(model.bone_parents, dtype=np.int16),
        "bone_labels": np.asarray(model.bone_labels),
        "weights": model.vertex_bone_weights.numpy().astype(np.float32),
        "weight_bones": model.vertex_bone_indices.numpy().astype(np.int16),
        "faces": model.faces.numpy().astype(np.int32),
    }
    if model.texture_coordinates is not None:
        root = get_anny_root_dir() / "data" / "segmentation"
        regions, names = _face_regions(model, root / "body_parts_segmentation.png", root / "body_parts_segmentation.yaml")
        arrays.update(
            uv=model.texture_coordinates.numpy().astype(np.float32),
            face_uv=model.face_texture_coordinate_indices.numpy().astype(np.int32),
            face_region=regions,
            region_names=np.asarray(names),
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / ASSET_NAME.format(topology=topology)
    _save_deterministic(path, arrays)
    entry = {
        "file": path.name,
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "bytes": path.stat().st_size,
        "command": f"pointcog export-body --topology {topology} --samples {samples} --seed {seed} --out {out_dir}",
        "seed": seed,
        "source": {"package": "anny", "version": anny.__version__, "rig": "anny", "topology": topology},
        "licence": "Anny code Apache-2.0 (NAVER Corp.); MakeHuman/MPFB2 data CC0 1.0 (shipped inside the anny wheel)",
        "vertices": V,
        "faces": int(len(arrays["faces"])),
        "bones": int(len(arrays["bone_parents"])),
        "shape_rank": int(rank),
        "shape_singular_values_kept_min_ratio": float(S[rank - 1] / S[0]),
        "adult_age": list(ADULT_AGE),
        "export_seconds": round(time.perf_counter() - t0, 1),
    }
    return entry


def _exact_rank(X: np.ndarray, Vt: np.ndarray) -> int:
    """Fewest components that reproduce every row of X to SHAPE_TOLERANCE_M per vertex."""
    lo, hi = 1, len(Vt)
    while lo < hi:  # the error only falls as components are added
        mid = (lo + hi) // 2
        R = X - (X @ Vt[:mid].T) @ Vt[:mid]
        if np.sqrt((R.reshape(len(X), -1, 3) ** 2).sum(axis=2)).max() <= SHAPE_TOLERANCE_M:
            hi = mid
        else:
            lo = mid + 1
    return lo


def _save_deterministic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` with fixed zip timestamps, so the same export gives the same bytes."""
    import io
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.save(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue())


def write_manifest(out_dir: Path, entries: list[dict]) -> Path:
    path = out_dir / "manifest.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    assets = {e["file"]: e for e in old.get("assets", [])}
    assets.update({e["file"]: e for e in entries})
    data = {"what": "skinned human body rigs exported from Anny for sim.body.rig", "assets": [assets[k] for k in sorted(assets)]}
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path
