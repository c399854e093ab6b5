"""Kinect v1 sensor model: noise statistics, quantisation, shadows, range, profiles, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pointcog.types import Intrinsics
from sim.rng import stream
from sim.sensor.kinect import (
    PROFILES,
    apply_color_model,
    apply_depth_model,
    axial_sigma,
    get_profile,
    lateral_sigma_px,
    projector_shadow_mask,
)

INTR = Intrinsics.kinect_v1()
H, W = INTR.height, INTR.width
KINECT = get_profile("kinect")
FB = INTR.fx * KINECT.baseline
M = 20  # border margin for "interior" statistics


def wall(z: float) -> np.ndarray:
    return np.full((H, W), z, np.float32)


def tilted_wall(z0: float, angle_deg: float) -> np.ndarray:
    """Plane through (0, 0, z0) rotated about the camera's vertical axis: z = z0 + x tan(a)."""
    t = np.tan(np.radians(angle_deg))
    a = (np.arange(W, dtype=np.float64)[None, :] - INTR.cx) / INTR.fx  # x = a z
    z = z0 / (1.0 - a * t)
    return np.broadcast_to(z, (H, W)).astype(np.float32)


def interior(a: np.ndarray) -> np.ndarray:
    return a[M:-M, M:-M]


def quant_step(z: float) -> float:
    return z * z * KINECT.subpixel / FB


def test_model_functions() -> None:
    assert axial_sigma(np.array([0.4]))[0] == pytest.approx(0.0012)
    assert axial_sigma(np.array([2.0]))[0] == pytest.approx(0.0012 + 0.0019 * 1.6**2)
    assert lateral_sigma_px(np.array([0.0]))[0] == pytest.approx(0.8)
    assert lateral_sigma_px(np.array([np.pi / 4]))[0] == pytest.approx(0.8 + 0.035)
    assert np.isfinite(lateral_sigma_px(np.array([np.pi / 2, 3.0]))).all()


@pytest.mark.parametrize("z", [1.0, 2.0, 3.0])
def test_axial_noise_on_flat_wall(z: float) -> None:
    out = interior(apply_depth_model(wall(z), INTR, KINECT, stream(1, "kinect", int(z))))
    assert (out > 0).all()
    assert np.std(out) == pytest.approx(float(axial_sigma(np.array([z]))[0]), rel=0.2)
    assert abs(np.mean(out) - z) < quant_step(z)


def test_axial_noise_on_tilted_wall() -> None:
    clean = tilted_wall(2.0, 30.0)
    out = apply_depth_model(clean, INTR, KINECT, stream(2, "kinect"))
    c, o = interior(clean), interior(out)
    assert (o > 0).all()
    resid = (o - c) / axial_sigma(c)
    assert np.std(resid) == pytest.approx(1.0, rel=0.2)
    assert abs(np.mean(o - c)) < quant_step(float(c.max()))


def test_disparity_is_quantised_to_subpixel_steps() -> None:
    prof = dataclasses.replace(KINECT, axial_noise=False)
    out = apply_depth_model(tilted_wall(2.0, 40.0), INTR, prof, stream(3, "kinect"))
    d = FB / out[out > 0].astype(np.float64)
    steps = d / KINECT.subpixel
    assert np.abs(steps - np.rint(steps)).max() < 1e-3
    assert len(np.unique(np.rint(steps))) > 10  # a slope crosses many levels


def slab_scene(z_near: float = 1.0, z_far: float = 3.0, left: int = 300, right: int = 400) -> np.ndarray:
    d = wall(z_far)
    d[100:380, left:right] = z_near
    return d


def test_shadow_width_matches_analytic_and_lies_left_of_slab() -> None:
    z_near, z_far, left = 1.0, 3.0, 300
    mask = projector_shadow_mask(slab_scene(z_near, z_far, left), INTR, KINECT.baseline)
    width = FB * (1 / z_near - 1 / z_far)  # about 29.5 px
    rows = mask[100:380]
    assert not mask[:100].any() and not mask[380:].any()  # nothing shadows rows without the slab
    assert not rows[:, left:].any()  # the slab and the wall to its right are lit
    counts = rows.sum(axis=1)
    assert (np.abs(counts - width) <= 1.0).all()
    cols = np.nonzero(rows[0])[0]
    assert cols.max() == left - 1 and np.all(np.diff(cols) == 1)  # one run, touching the slab


def test_shadows_are_zero_in_the_output_and_no_surface_never_occludes() -> None:
    d = slab_scene()
    prof = dataclasses.replace(KINECT, axial_noise=False, lateral_noise=False)
    out = apply_depth_model(d, INTR, prof, stream(4, "kinect"))
    mask = projector_shadow_mask(d, INTR, KINECT.baseline)
    assert (out[mask] == 0).all() and (out[~mask] > 0).all()
    holes = wall(2.0)
    holes[:, 300:310] = 0.0  # a hole (no surface) casts no shadow
    assert not projector_shadow_mask(holes, INTR, KINECT.baseline).any()


def test_tilted_wall_has_no_self_shadow() -> None:
    for angle in (-60.0, 60.0):
        assert not projector_shadow_mask(tilted_wall(2.0, angle), INTR, KINECT.baseline).any()


def test_lateral_noise_makes_edges_jagged_but_keeps_interiors() -> None:
    d = slab_scene()
    prof = dataclasses.replace(KINECT, axial_noise=False, shadows=False, subpixel=0.0)
    out = apply_depth_model(d, INTR, prof, stream(5, "kinect"))
    assert np.array_equal(out[150:330, 320:380], d[150:330, 320:380])
    edge = out[150:330, 395:405]
    assert (edge != d[150:330, 395:405]).mean() > 0.05  # silhouette pixels swap depths
    assert set(np.unique(edge)) <= {np.float32(1.0), np.float32(3.0)}  # no invented depths


@pytest.mark.parametrize("z", [0.3, 5.0])
def test_range_cut(z: float) -> None:
    assert not apply_depth_model(wall(z), INTR, KINECT, stream(6, "kinect")).any()


def test_clean_profile_returns_input_exactly() -> None:
    d = slab_scene()
    d[:10, :10] = 0.0
    d[10:20, :10] = 7.0  # no range cut either
    out = apply_depth_model(d, INTR, get_profile("clean"), stream(7, "kinect"))
    assert out.dtype == np.float32 and out.tobytes() == d.tobytes() and out is not d
    rgb = stream(7, "rgb").integers(0, 256, (H, W, 3), dtype=np.uint8)
    assert apply_color_model(rgb, get_profile("clean"), stream(7, "c")).tobytes() == rgb.tobytes()


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_same_seed_same_bytes_different_seed_differs(name: str) -> None:
    prof = get_profile(name)
    d = slab_scene()
    rgb = np.full((H, W, 3), 128, np.uint8)

    def run(seed: int) -> bytes:
        rng = stream(seed, "sensor")
        return apply_depth_model(d, INTR, prof, rng).tobytes() + apply_color_model(rgb, prof, rng).tobytes()

    assert run(8) == run(8)
    if name != "clean":
        assert run(8) != run(9)


def test_eight_bit_profile_error_on_wall() -> None:
    out = apply_depth_model(wall(2.0), INTR, get_profile("kinect-8bit"), stream(10, "kinect"))
    o = interior(out)
    assert (o > 0).all()
    step = KINECT.max_range / 255
    assert np.mean(np.abs(o - 2.0)) < 0.03
    assert np.abs(o - 2.0).max() < 4 * step + 4 * float(axial_sigma(np.array([2.0]))[0])
    levels = o / step
    assert np.abs(levels - np.rint(levels)).max() < 1e-3  # values are 8-bit levels


def test_eight_bit_keeps_invalid_zero() -> None:
    d = slab_scene()
    d[:, :100] = 0.0
    out = apply_depth_model(d, INTR, get_profile("kinect-8bit"), stream(11, "kinect"))
    assert (out[:, :90] == 0).all()


def test_unknown_profile_names_it() -> None:
    with pytest.raises(ValueError, match="kinect-9000") as info:
        get_profile("kinect-9000")
    assert "kinect-8bit" in str(info.value) and "clean" in str(info.value)


def test_nan_and_inf_are_no_reading() -> None:
    d = wall(2.0)
    d[200:210, 300:310] = np.nan
    d[0:5, 0:5] = np.inf
    d[5:10, 0:5] = -1.0
    clean = apply_depth_model(d, INTR, get_profile("clean"), stream(12, "kinect"))
    assert (clean[200:210, 300:310] == 0).all() and (clean[0:10, 0:5] == 0).all()
    for name in ("kinect", "kinect-8bit"):
        out = apply_depth_model(d, INTR, get_profile(name), stream(12, "kinect"))
        assert np.isfinite(out).all()
        assert (out[200:210, 300:310] == 0).mean() > 0.5  # mostly a hole (lateral noise jags its rim)


def test_color_noise_statistics_and_clipping() -> None:
    rgb = np.full((H, W, 3), 128, np.uint8)
    rgb[:, :100] = 0
    rgb[:, -100:] = 255
    out = apply_color_model(rgb, KINECT, stream(13, "rgb"))
    assert out.dtype == np.uint8 and out.shape == rgb.shape
    mid = out[:, 200:400].astype(np.float64) - 128
    assert np.std(mid) == pytest.approx(np.sqrt(2.0**2 + 1 / 12), rel=0.05)
    assert abs(np.mean(mid)) < 0.05
    assert out[:, :100].min() == 0 and out[:, :100].mean() > 0  # clipped at 0, not wrapped
    assert out[:, -100:].max() == 255 and out[:, -100:].mean() < 255
