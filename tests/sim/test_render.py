"""Renderer features checked on a plain quad in front of the camera."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from pointcog.types import Intrinsics
from sim.parts import VisualPart
from sim.render import Renderer


def _quad(z: float = 2.0) -> trimesh.Trimesh:
    """A 4 m square at depth z in the optical frame, facing the camera (its normal is -z): it fills the view."""
    v = np.array([[-2.0, -2.0, z], [2.0, -2.0, z], [2.0, 2.0, z], [-2.0, 2.0, z]])
    return trimesh.Trimesh(v, np.array([[0, 2, 1], [0, 3, 2]]), process=False)


def _render(part: VisualPart) -> tuple[np.ndarray, np.ndarray]:
    r = Renderer(Intrinsics.kinect_v1(160, 120))
    try:
        r.add_part("quad", part, 7)
        rgb, _, ids = r.render(np.eye(4))
    finally:
        r.close()
    return rgb, ids


def test_vertex_colours_multiply_the_base_colour_and_leave_the_instance_ids():
    flat_rgb, flat_ids = _render(VisualPart("q", _quad(), (0.8, 0.2, 0.1), "human"))
    colours = np.tile([0.8, 0.2, 0.1], (4, 1))
    vc_rgb, vc_ids = _render(VisualPart("q", _quad(), (1.0, 1.0, 1.0), "human", vertex_colors=colours))
    assert (flat_ids == 7).all() and np.array_equal(vc_ids, flat_ids)
    assert np.abs(vc_rgb.astype(int) - flat_rgb).max() <= 1  # float32 vs float64 rounding of the same colour
    left_dark = np.array([[0.1, 0.1, 0.1], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.1, 0.1, 0.1]])
    rgb, _ = _render(VisualPart("q", _quad(), (1.0, 1.0, 1.0), "human", vertex_colors=left_dark))
    assert rgb[60, 10].mean() < rgb[60, 80].mean() < rgb[60, 150].mean()  # interpolated across the quad


def test_vertex_colours_of_the_wrong_shape_are_refused_by_name():
    with pytest.raises(ValueError, match="part 'quad': vertex_colors has shape"):
        _render(VisualPart("q", _quad(), (1.0, 1.0, 1.0), "human", vertex_colors=np.ones((3, 3))))
