"""The numpy body rig against analytic answers and, where the bodies extra is installed, against Anny itself."""

from __future__ import annotations

import numpy as np
import pytest

from sim.body.rig import BodyAssetError, BodyRig, Phenotype, load_rig


def _rotation(axis, deg: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    t = np.radians(deg)
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def _random_pose(rig: BodyRig, seed: int, deg: float = 25.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    L = np.stack([_rotation(rng.normal(size=3), rng.uniform(-deg, deg)) for _ in rig.bone_labels])
    return L


PHENOTYPES = [
    Phenotype(),
    Phenotype(gender=0.0, age=1.0, muscle=1.0, weight=0.1, height=0.9, proportions=0.2),
    Phenotype(gender=1.0, age=2 / 3, muscle=0.2, weight=0.9, height=0.1, proportions=0.8),
]


def test_identity_pose_gives_the_rest_mesh():
    rig = load_rig()
    rest = rig.rest(Phenotype())
    posed = rig.pose(rest)
    assert np.abs(posed.vertices - rest.vertices).max() < 1e-6
    np.testing.assert_allclose(posed.heads, rest.heads, atol=1e-12)


def test_a_rotation_at_the_root_moves_the_body_rigidly():
    rig = load_rig()
    rest = rig.rest(Phenotype())
    R = _rotation([0.3, -0.2, 1.0], 40.0)
    L = np.broadcast_to(np.eye(3), (len(rig.bone_labels), 3, 3)).copy()
    L[0] = R
    posed = rig.pose(rest, L, root_translation=(0.5, -1.0, 0.2))
    h0 = rest.heads[0]
    expected = (rest.vertices - h0) @ R.T + h0 + [0.5, -1.0, 0.2]
    assert np.abs(posed.vertices - expected).max() < 1e-6


def test_bones_keep_their_lengths_in_any_pose():
    rig = load_rig()
    rest = rig.rest(PHENOTYPES[1])
    posed = rig.pose(rest, _random_pose(rig, 3))
    par = rig.bone_parents[1:]
    before = np.linalg.norm(rest.heads[1:] - rest.heads[par], axis=1)
    after = np.linalg.norm(posed.heads[1:] - posed.heads[par], axis=1)
    np.testing.assert_allclose(after, before, atol=1e-12)


def test_phenotypes_change_stature_in_the_expected_direction():
    rig = load_rig()
    tall, short = (rig.rest(Phenotype(height=h)).vertices for h in (1.0, 0.0))
    assert np.ptp(tall[:, 2]) > np.ptp(short[:, 2]) + 0.2


def test_adult_ages_only():
    with pytest.raises(ValueError, match="Phenotype.age must be in"):
        Phenotype(age=0.3)
    with pytest.raises(ValueError, match="Phenotype.weight must be in"):
        Phenotype(weight=1.5)


def test_a_missing_or_broken_asset_is_named(tmp_path):
    with pytest.raises(BodyAssetError, match="body asset not found"):
        BodyRig(tmp_path / "none.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(BodyAssetError, match="bad.npz: not a readable body asset"):
        BodyRig(bad)
    np.savez(tmp_path / "empty.npz", faces=np.zeros((1, 3), int))
    with pytest.raises(BodyAssetError, match="lacks arrays"):
        BodyRig(tmp_path / "empty.npz")


@pytest.mark.parametrize("index", range(len(PHENOTYPES)))
def test_numpy_skinning_equals_annys_own_output(index):
    torch = pytest.importorskip("torch", reason="the bodies extra (torch, anny) is not installed")
    anny = pytest.importorskip("anny", reason="the bodies extra (torch, anny) is not installed")
    rig = load_rig()
    ph = PHENOTYPES[index]
    model = _anny_model(anny)
    rest = rig.rest(ph)
    posed = rig.pose(rest, _random_pose(rig, 10 + index), root_translation=(0.1, 0.2, -0.3))
    W = torch.tensor(rig.bone_frames(rest, posed))[None]
    kwargs = {k: torch.tensor([getattr(ph, k)], dtype=torch.float64) for k in model.phenotype_labels}
    with torch.no_grad():
        out = model(pose_parameters=W, phenotype_kwargs=kwargs, pose_parameterization="world")
    np.testing.assert_allclose(rest.vertices, out["rest_vertices"][0].numpy(), atol=1e-5, rtol=0)
    np.testing.assert_allclose(rest.heads, out["rest_bone_heads"][0].numpy(), atol=1e-6, rtol=0)
    np.testing.assert_allclose(posed.vertices, out["vertices"][0].numpy(), atol=1e-5, rtol=0)


_MODEL: list = []


def _anny_model(anny):
    if not _MODEL:
        _MODEL.append(anny.Anny(topology="anny", rig="anny"))
    return _MODEL[0]


def test_rest_shapes_do_not_depend_on_the_blas_thread_count():
    """The same phenotypes give the same rest bodies, bit for bit, with 1 and with 2 OpenBLAS threads (a BLAS
    product's sums depend on its thread count; the same seed must give the same dataset on any machine)."""
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, numpy as np\n"
        "from sim.body.rig import load_rig, Phenotype\n"
        "rig = load_rig(); rng = np.random.default_rng(0); h = hashlib.sha256()\n"
        "for _ in range(10):\n"
        "    ph = Phenotype(gender=rng.uniform(), age=rng.uniform(0.67, 1), muscle=rng.uniform(), "
        "weight=rng.uniform(), height=rng.uniform(), proportions=rng.uniform())\n"
        "    r = rig._rest(ph); h.update(r.vertices.tobytes()); h.update(r.heads.tobytes())\n"
        "print(h.hexdigest())\n"
    )
    digests = set()
    for threads in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        digests.add(out.stdout.strip().splitlines()[-1])
    assert len(digests) == 1, digests


def test_skinning_by_weight_slots_equals_the_dense_product_bit_for_bit():
    import copy

    rig = load_rig()
    assert rig._skin_slots is not None  # the shipped asset's weights fill each vertex's first slots
    rest = rig.rest(PHENOTYPES[1])
    _, _, T = rig.bones(rest, _random_pose(rig, 3, deg=60.0), (0.1, -0.2, 0.3))
    dense = np.einsum("vk,vkij->vij", rig.weights, T[rig.weight_bones, :3, :])
    want = np.einsum("vij,vj->vi", dense[:, :, :3], rest.vertices) + dense[:, :, 3]
    got = rig.skin(rest.vertices, T)
    assert got.tobytes() == want.tobytes() and np.abs(got - rest.vertices).max() > 0.1
    # a zero weight before a non-zero one: the dense product (the same sums, so the same vertices)
    swapped = copy.copy(rig)
    swapped.__dict__.pop("_skin_slots", None)
    swapped.weights, swapped.weight_bones = rig.weights[:, ::-1].copy(), rig.weight_bones[:, ::-1].copy()
    assert swapped._skin_slots is None
    np.testing.assert_allclose(swapped.skin(rest.vertices, T), want, atol=1e-12, rtol=0)
