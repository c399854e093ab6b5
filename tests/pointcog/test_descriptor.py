"""DSA and D2 descriptors: yaw invariance, shape sensitivity, empty clouds."""

from __future__ import annotations

import numpy as np
import pytest

from pointcog import descriptor
from pointcog.descriptor import DESCRIPTORS, DescriptorConfig

UP = np.array([0.0, 0.0, 1.0])


def _box(rng, n=6000, e=(0.6, 0.4, 0.3)):
    e = np.asarray(e)
    p = rng.uniform(-0.5, 0.5, (n, 3)) * e
    k = rng.integers(0, 3, n)
    p[np.arange(n), k] = rng.choice([-0.5, 0.5], n) * e[k]
    return p + [0, 0, e[2] / 2]


def _cylinder(rng, n=6000, r=0.22, h=0.45):
    t = rng.uniform(-np.pi, np.pi, n)
    return np.c_[r * np.cos(t), r * np.sin(t), rng.uniform(0, h, n)]


def _sphere(rng, n=6000, r=0.25):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True) * r + [0, 0, r]


def _rz(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("method", DESCRIPTORS)
def test_invariant_to_rotation_about_vertical_and_shape_sensitive(method):
    rng = np.random.default_rng(1)
    cfg = DescriptorConfig(method=method)
    box = _box(rng)
    ref = descriptor.run(box, cfg, up=UP)
    assert ref.found and ref.vector.shape == (cfg.length,) and ref.method == method
    # 37 deg about z plus a floor translation: < 5 % relative L2 change (grid sampling only)
    tol = 0.05
    for deg in (37.0, 123.0):
        rot = descriptor.run(box @ _rz(deg).T + [1.5, -0.7, 0.0], cfg, up=UP).vector
        assert _rel(rot, ref.vector) < tol
    # other shapes of similar size are clearly apart (> 2x the tolerance)
    for other in (_cylinder(rng), _sphere(rng)):
        assert _rel(descriptor.run(other, cfg, up=UP).vector, ref.vector) > 2 * tol


def test_dsa_pan_is_about_the_given_up_axis():
    rng = np.random.default_rng(2)
    box = _box(rng)
    # the same box in a y-up world: rotating about y is a yaw there
    R = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # z -> y
    y_up = box @ R.T
    ref = descriptor.run(y_up, up=np.array([0.0, 1.0, 0.0])).vector
    a = np.radians(37)
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rot = descriptor.run(y_up @ Ry.T, up=np.array([0.0, 1.0, 0.0])).vector
    assert _rel(rot, ref) < 0.05


def test_dsa_keeps_size_and_reconstructs():
    rng = np.random.default_rng(3)
    small, big = _sphere(rng, r=0.15), _sphere(rng, r=0.3)
    assert _rel(descriptor.run(small).vector, descriptor.run(big).vector) > 0.3
    cfg = DescriptorConfig()
    rho = descriptor.deformation_map(_box(rng), cfg, UP)
    assert rho.shape == cfg.grid and rho.min() >= cfg.rho0
    z = descriptor.coefficients(rho, 32, 16)  # Eq. 4.2 with enough harmonics approximates Eq. 4.1
    assert np.abs(descriptor.reconstruct(z, cfg.grid) - rho).mean() < 0.1 * rho.mean()


@pytest.mark.parametrize("method", DESCRIPTORS)
@pytest.mark.parametrize("cloud", [np.zeros((0, 3)), np.ones((1, 3)), np.full((10, 3), np.nan), np.ones((50, 3)), np.zeros((4, 2))])
def test_degenerate_clouds_say_nothing_found(method, cloud):
    d = descriptor.run(cloud, DescriptorConfig(method=method), up=UP)
    assert not d.found and d.vector is None and d.reason


def test_deterministic_on_a_large_cloud():
    """Same cloud, same bytes. (Its speed is a benchmark's to measure, `pointcog bench`'s descriptor stage, not a
    timed unit test's: a 5 ms bound here failed on a slower VM.)"""
    rng = np.random.default_rng(4)
    big = _box(rng, n=20000)
    for method in DESCRIPTORS:
        cfg = DescriptorConfig(method=method)
        a, b = descriptor.run(big, cfg, up=UP), descriptor.run(big, cfg, up=UP)
        assert a.vector.shape == (cfg.length,) and np.isfinite(a.vector).all()
        assert a.vector.tobytes() == b.vector.tobytes()


def test_hole_filling_makes_a_sparse_cloud_look_like_a_dense_one():
    from pointcog.descriptor import deformation_map

    rng = np.random.default_rng(3)

    def cyl(n):
        a, z = rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 0.6, n)
        return np.c_[0.2 * np.cos(a), 0.2 * np.sin(a), z]

    dense, sparse = cyl(20000), cyl(600)
    base = DescriptorConfig()
    filled = DescriptorConfig(fill=2)
    gap = lambda cfg: np.abs(deformation_map(dense, cfg) - deformation_map(sparse, cfg)).mean()
    assert gap(filled) < 0.7 * gap(base)  # measured: 0.065 vs 0.108 m mean cell difference
    both = DescriptorConfig(method="dsa+d2")
    v = descriptor.run(dense, both).vector
    assert v.shape == (both.length,) and np.allclose(v[:64], descriptor.run(dense).vector)
