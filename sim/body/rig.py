"""Run-time body rig: Anny's adult phenotypes, forward kinematics and linear blend skinning in numpy.

The asset (``assets/bodies/anny_<topology>.npz``, written by :mod:`sim.body.export`)
holds everything; torch and anny are never imported here.

Frames and conventions (Anny's, metres): z up, the body faces -y, its left side
is +x. A pose gives every bone a rotation ``L`` in world axes about its head,
applied on top of its parent's: the posed rotation is ``G_c = G_p L_c`` and the
posed head ``h'_c = h'_p + G_p (h_c - h_p)``. The skinning transform of a bone is
``T_c = [G_c | h'_c - G_c h_c]``; a vertex moves by the weighted sum of its
bones' ``T_c`` (linear blend skinning, Anny's default). The posed bone frames
``W_c = T_c P_c`` (``P_c`` the rest frame) are what Anny's ``world`` pose
parameterisation takes, which is how the tests compare the two.
"""

from __future__ import annotations

import bisect
import functools
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import SimError
from sim.resources import resource_path

ASSET_DIR = resource_path("bodies")
DEFAULT_TOPOLOGY = "anny"

#: Anny's phenotype variations, in the order of its blend-weight table's columns.
_VARIATIONS: tuple[tuple[str, int], ...] = (
    ("race", 3),
    ("gender", 2),
    ("age", 5),
    ("muscle", 3),
    ("weight", 3),
    ("height", 2),
    ("proportions", 2),
    ("cupsize", 3),
    ("firmness", 3),
)
ADULT_AGE = (2.0 / 3.0, 1.0)
#: Each variation's interpolation anchors (age from Anny's 'baby' -1/3); race is not interpolated.
_ANCHORS: tuple[tuple[str, np.ndarray | None], ...] = tuple(
    (name, None if name == "race" else np.linspace(-1.0 / 3.0, 1.0, n) if name == "age" else np.linspace(0.0, 1.0, n))
    for name, n in _VARIATIONS
)
_RACE_MIX = np.full(3, 1.0 / 3.0)  # Anny's default: the three equally mixed
_KEYS = (
    "vertices_base",
    "shape_map",
    "shape_offset",
    "shape_basis",
    "phen_mask",
    "phen_projection",
    "heads_template",
    "heads_blend",
    "orient_template",
    "orient_blend",
    "bone_parents",
    "bone_labels",
    "weights",
    "weight_bones",
    "faces",
)


class BodyAssetError(SimError, RuntimeError):
    """The body asset is missing or malformed; the message names the file and what is wrong."""


@dataclass(frozen=True)
class Phenotype:
    """Anny's phenotype parameters, each in [0, 1] (age: adults only, Anny's 'young' 2/3 to 'old' 1)."""

    gender: float = 0.5  # 0 male, 1 female
    age: float = 0.75
    muscle: float = 0.5
    weight: float = 0.5
    height: float = 0.5
    proportions: float = 0.5

    def __post_init__(self) -> None:
        for name in ("gender", "muscle", "weight", "height", "proportions"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"Phenotype.{name} must be in [0, 1], got {value}")
            object.__setattr__(self, name, value)
        age = float(self.age)
        if not ADULT_AGE[0] - 1e-12 <= age <= ADULT_AGE[1]:
            raise ValueError(f"Phenotype.age must be in [{ADULT_AGE[0]:.4f}, 1] (adults), got {age}")
        object.__setattr__(self, "age", age)


@dataclass(frozen=True)
class RestBody:
    """One phenotype's rest mesh and skeleton."""

    vertices: np.ndarray  # (V, 3)
    heads: np.ndarray  # (B, 3) bone heads (joint centres)
    orientations: np.ndarray  # (B, 3, 3) rest bone frames' rotations


@dataclass(frozen=True)
class PosedBody:
    vertices: np.ndarray  # (V, 3)
    heads: np.ndarray  # (B, 3) posed bone heads
    rotations: np.ndarray  # (B, 3, 3) G: each bone's rotation from rest
    transforms: np.ndarray  # (B, 4, 4) T: skinning transforms


def _interpolation(value: float, anchors: np.ndarray) -> np.ndarray:
    """Linear interpolation weights of ``value`` on increasing ``anchors`` (clamped), as Anny computes them
    (in Python floats: the same IEEE arithmetic as numpy's clip and searchsorted, without their call overhead)."""
    points = anchors.tolist()
    value = min(max(float(value), points[0]), points[-1])
    i = min(max(bisect.bisect_left(points, value), 1), len(points) - 1)
    alpha = (value - points[i - 1]) / (points[i] - points[i - 1])
    w = np.zeros(len(points))
    w[i - 1], w[i] = 1.0 - alpha, alpha
    return w


def _special_procrustes(M: np.ndarray) -> np.ndarray:
    """(N,3,3) rotations closest to the matrices M (Frobenius): U diag(1, 1, det) V^T."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[:, :, 2] *= d[:, None]
    return U @ Vt


class BodyRig:
    """A loaded body asset: rest shapes from phenotypes, posing and skinning."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        a = _load(self.path)
        self._a = a
        self.faces: np.ndarray = a["faces"]
        self.bone_labels: tuple[str, ...] = tuple(str(s) for s in a["bone_labels"])
        self.bone_parents: np.ndarray = a["bone_parents"].astype(np.int64)
        self.bone_index = {name: i for i, name in enumerate(self.bone_labels)}
        self.weights: np.ndarray = a["weights"].astype(np.float64)
        self.weight_bones: np.ndarray = a["weight_bones"].astype(np.int64)
        #: the bone that weighs most on each vertex (part labels: fingertip, arms, clothes)
        self.dominant_bone: np.ndarray = self.weight_bones[np.arange(len(self.weights)), self.weights.argmax(axis=1)]
        self.uv = a.get("uv")
        self.face_uv = a.get("face_uv")
        self.face_region = a.get("face_region")
        self.region_names: tuple[str, ...] = tuple(str(s) for s in a["region_names"]) if "region_names" in a else ()
        self.levels = _depth_levels(self.bone_parents)
        self.n_vertices = len(a["vertices_base"])
        self._points: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._check()

    def _check(self) -> None:
        a, V, B = self._a, self.n_vertices, len(self.bone_labels)
        K = a["phen_projection"].shape[1]
        expected = {
            "shape_map": (K, None),
            "shape_basis": (None, V, 3),
            "heads_template": (B, 3),
            "heads_blend": (K, B, 3),
            "orient_template": (B, 3, 3),
            "orient_blend": (K, B, 3, 3),
            "weights": (V, None),
            "weight_bones": a["weights"].shape,
            "bone_parents": (B,),
            "phen_mask": (None, 26),
        }
        for key, shape in expected.items():
            got = a[key].shape
            if len(got) != len(shape) or any(s is not None and s != g for s, g in zip(shape, got)):
                raise BodyAssetError(f"{self.path}: array {key!r} has shape {got}, expected {shape}")
        if self.faces.max() >= V or self.weight_bones.max() >= B:
            raise BodyAssetError(f"{self.path}: faces or weight_bones index past the mesh or the skeleton")

    # ----- rest shape ---------------------------------------------------------------------------
    def coefficients(self, ph: Phenotype) -> np.ndarray:
        """Anny's phenotype blendshape coefficients (its compact basis) for ``ph``."""
        values = {
            "gender": ph.gender,
            "age": ph.age,
            "muscle": ph.muscle,
            "weight": ph.weight,
            "height": ph.height,
            "proportions": ph.proportions,
            "cupsize": 0.5,
            "firmness": 0.5,
        }
        phens = np.concatenate([_RACE_MIX if anchors is None else _interpolation(values[name], anchors) for name, anchors in _ANCHORS])
        mask, keep = self._mask
        weights = np.prod(phens[None, :] * mask + keep, axis=1)
        return weights @ self._a["phen_projection"]

    def rest_points(self, ph: Phenotype, index: np.ndarray) -> np.ndarray:
        """Rest positions of a few vertices only (cheap: for fitting a phenotype to a stature)."""
        a = self._a
        z = self.coefficients(ph) @ self._shape_map - a["shape_offset"]
        base, basis = self._points_of(tuple(int(i) for i in np.asarray(index).ravel()))
        return base + np.einsum("r,rvi->vi", z, basis)

    @functools.cached_property
    def _mask(self) -> tuple[np.ndarray, np.ndarray]:
        """The phenotype mask as float64 and its complement (1 - mask), made once."""
        mask = self._a["phen_mask"].astype(np.float64)
        return mask, 1.0 - mask

    @functools.cached_property
    def _shape_map(self) -> np.ndarray:
        return self._a["shape_map"].astype(np.float64)

    @functools.cached_property
    def _shape_basis(self) -> np.ndarray:
        """The shape basis as a float64 (rank, 3V) matrix, cast once (the product casts it to float64 anyway)."""
        basis = self._a["shape_basis"]
        return basis.reshape(len(basis), -1).astype(np.float64)

    @functools.cached_property
    def _vertices_base(self) -> np.ndarray:
        return self._a["vertices_base"].astype(np.float64)

    def warm(self) -> None:
        """Make the float64 copies :meth:`rest` uses and :meth:`skin`'s slots now (before forking workers,
        so they share them)."""
        _ = self._mask, self._shape_map, self._shape_basis, self._vertices_base, self._skin_slots

    def _points_of(self, index: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(base positions as float64, shape basis rows) of a few vertices, kept per index tuple."""
        got = self._points.get(index)
        if got is None:
            a, ix = self._a, np.array(index, dtype=np.int64)
            got = self._points[index] = (a["vertices_base"][ix].astype(np.float64), a["shape_basis"][:, ix])
        return got

    def rest(self, ph: Phenotype) -> RestBody:
        return _rest(self, ph)

    def _rest(self, ph: Phenotype) -> RestBody:
        a = self._a
        c = self.coefficients(ph)
        # np.einsum's own loops, not BLAS: a BLAS product's sums depend on its thread count, and the same seed
        # must give the same body on any machine
        z = np.einsum("k,kn->n", c, self._shape_map) - a["shape_offset"]
        vertices = self._vertices_base + np.einsum("k,kn->n", z, self._shape_basis).reshape(-1, 3)
        heads = a["heads_template"] + np.einsum("k,kbi->bi", c, a["heads_blend"])
        M = a["orient_template"] + np.einsum("k,kbij->bij", c, a["orient_blend"])
        return RestBody(vertices, heads, _special_procrustes(M))

    # ----- posing -------------------------------------------------------------------------------
    def pose(self, rest: RestBody, local: np.ndarray | None = None, root_translation=(0.0, 0.0, 0.0)) -> PosedBody:
        """Skin ``rest`` with per-bone world-axis rotations ``local`` (B,3,3; identity where None)."""
        G, heads, T = self.bones(rest, local, root_translation)
        return PosedBody(self.skin(rest.vertices, T), heads, G, T)

    def bones(
        self, rest: RestBody, local: np.ndarray | None = None, root_translation=(0.0, 0.0, 0.0)
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pose` without the skinning: (G, posed heads, skinning transforms T)."""
        B = len(self.bone_labels)
        L = np.broadcast_to(np.eye(3), (B, 3, 3)) if local is None else np.asarray(local, dtype=np.float64)
        if L.shape != (B, 3, 3):
            raise ValueError(f"local rotations must have shape ({B}, 3, 3), got {L.shape}")
        G, heads = self.forward_kinematics(rest, L, np.asarray(root_translation, dtype=np.float64))
        T = np.zeros((B, 4, 4))
        T[:, :3, :3] = G
        T[:, :3, 3] = heads - np.einsum("bij,bj->bi", G, rest.heads)
        T[:, 3, 3] = 1.0
        return G, heads, T

    def forward_kinematics(self, rest: RestBody, L: np.ndarray, root_translation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G, posed heads): rotations composed root to leaves, one batched product per depth level."""
        G = np.empty_like(L)
        heads = np.empty_like(rest.heads)
        G[0] = L[0]
        heads[0] = rest.heads[0] + root_translation
        par = self.bone_parents
        for level in self.levels[1:]:
            p = par[level]
            G[level] = G[p] @ L[level]
            heads[level] = heads[p] + np.einsum("bij,bj->bi", G[p], rest.heads[level] - rest.heads[p])
        return G, heads

    def skin(self, vertices: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Linear blend skinning: each vertex by the weighted sum of its bones' 3x4 transforms.

        The sum runs over the weight slots in order, adding each slot's term only to the vertices whose
        weight there is not zero (a zero weight adds nothing): with the vertices ordered by how many weights
        they hold (:attr:`_skin_slots`) each slot's vertices are a prefix, and the sums match the dense
        (vertices, slots) product's bit for bit. An asset with a zero weight before a non-zero one takes
        the dense product."""
        T34 = T[:, :3, :]
        if self._skin_slots is None:
            blended = np.einsum("vk,vkij->vij", self.weights, T34[self.weight_bones])
            return np.einsum("vij,vj->vi", blended[:, :, :3], vertices) + blended[:, :, 3]
        order, inverse, slots = self._skin_slots
        blended = np.zeros((len(order), 3, 4))
        for n, w, bones in slots:
            blended[:n] += w * T34[bones]
        out = np.einsum("vij,vj->vi", blended[:, :, :3], np.asarray(vertices)[order]) + blended[:, :, 3]
        return out[inverse]

    @functools.cached_property
    def _skin_slots(self) -> tuple[np.ndarray, np.ndarray, tuple[tuple[int, np.ndarray, np.ndarray], ...]] | None:
        """(vertex order, its inverse, per weight slot: (how many of the ordered vertices have a weight
        there, their weights as (n,1,1), their bones)) for :meth:`skin`; None where a vertex has a zero
        weight before a non-zero one (its slots are not a prefix)."""
        held = self.weights != 0
        if (held[:, 1:] & ~held[:, :-1]).any():
            return None
        count = held.sum(axis=1)
        order = np.argsort(-count, kind="stable")
        w, bones = self.weights[order], self.weight_bones[order]
        slots = []
        for k in range(w.shape[1]):
            n = int((count > k).sum())
            slots.append((n, np.ascontiguousarray(w[:n, k])[:, None, None], np.ascontiguousarray(bones[:n, k])))
        return order, np.argsort(order), tuple(slots)

    def bone_frames(self, rest: RestBody, posed: PosedBody) -> np.ndarray:
        """(B,4,4) posed bone frames W = T P (Anny's 'world' pose parameterisation)."""
        W = np.zeros((len(self.bone_labels), 4, 4))
        W[:, :3, :3] = posed.rotations @ rest.orientations
        W[:, :3, 3] = posed.heads
        W[:, 3, 3] = 1.0
        return W


@functools.lru_cache(maxsize=64)
def _rest(rig: BodyRig, ph: Phenotype) -> RestBody:
    rest = rig._rest(ph)
    for arr in (rest.vertices, rest.heads, rest.orientations):
        arr.setflags(write=False)
    return rest


def _depth_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Bone indices grouped by depth (the root alone first): each level's parents lie in earlier levels."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for i in range(1, len(parents)):
        if not 0 <= parents[i] < i:
            raise BodyAssetError(f"bone {i}'s parent {parents[i]} does not come before it")
        depth[i] = depth[parents[i]] + 1
    return [np.flatnonzero(depth == d) for d in range(depth.max() + 1)]


def _load(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise BodyAssetError(f"{path}: body asset not found (rebuild it with `pointcog export-body`, see assets/bodies/manifest.json)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError) as exc:
        raise BodyAssetError(f"{path}: not a readable body asset ({type(exc).__name__}: {exc})") from exc
    missing = [k for k in _KEYS if k not in arrays]
    if missing:
        raise BodyAssetError(f"{path}: body asset lacks arrays {missing}")
    return arrays


def load_rig(topology: str = DEFAULT_TOPOLOGY) -> BodyRig:
    """The shipped rig of a topology, loaded once per process (``load_rig()`` and ``load_rig("anny")`` are one)."""
    return _load_rig(str(topology))


@functools.lru_cache(maxsize=4)
def _load_rig(topology: str) -> BodyRig:
    return BodyRig(ASSET_DIR / f"anny_{topology}.npz")
