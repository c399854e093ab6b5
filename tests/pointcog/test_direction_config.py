"""DirectionConfig nested per method: every setting the flat config had, at the same default, in one place."""

from __future__ import annotations

import dataclasses
import operator
from typing import Any

import pytest

from pointcog.direction import DirectionConfig, ThesisConfig, ThesisReading

#: The flat config's field (before the nesting) -> where it lives now and its default then.
FLAT_DEFAULTS = {
    "method": ("method", "thesis"),
    "n1": ("thesis.n1", 3),
    "sigma1": ("thesis.sigma1", 2.0),
    "n2": ("thesis.n2", 2),
    "sigma2": ("thesis.sigma2", 2.0),
    "finger_length": ("tip_line.length", 0.08),
    "tip_share": ("tip_share", 0.03),
    "irls_iters": ("tip_line.irls_iters", 5),
    "irls_scale": ("tip_line.irls_scale", 0.015),
    "min_points": ("min_points", 5),
    "min_arm_points": ("min_arm_points", 5),
    "finger_search": ("finger.search", 0.05),
    "finger_min": ("finger.search_min", 0.025),
    "finger_radius": ("finger.radius", 0.012),
    "finger_cone_deg": ("finger.cone_deg", 60.0),
    "finger_candidates": ("finger.candidates", 96),
    "finger_refine": ("finger.refine", 2),
    "finger_check": ("finger.check", 0.035),
    "finger_ring": ("finger.ring", 2.5),
    "finger_max_ring": ("finger.max_ring", 0.5),
    "finger_gate_deg": ("finger.gate_deg", 35.0),
    "finger_other_end": ("finger.other_end", 0.2),
    "finger_other_end_arm": ("finger.other_end_arm", 30),
    "plus_gate_deg": ("plus.gate_deg", 45.0),
    "finger_blend_depth": ("plus.blend_depth", 2.75),
    "finger_blend_power": ("plus.blend_power", 4.0),
    "image_grow": ("image.grow", 0.1),
    "image_colour": ("image.colour", 2.5),
    "image_depth_gate": ("image.depth_gate", 0.1),
    "image_min": ("image.search_min", 0.02),
    "image_search": ("image.search", 0.06),
    "image_radius": ("image.radius", 0.008),
    "image_min_radius_px": ("image.min_radius_px", 0.9),
    "image_cone_deg": ("image.cone_deg", 50.0),
    "image_ring": ("image.ring", 2.5),
    "image_max_ring": ("image.max_ring", 0.7),
    "image_foreshortening": ("image.foreshortening", 0.3),
    "image_gate_deg": ("image.gate_deg", 25.0),
    "hand_line_depth": ("plus.hand_line_depth", 2.5),
    "hand_line_share": ("plus.hand_line_share", 0.01),
    "hand_line_gate_deg": ("plus.hand_line_gate_deg", 30.0),
    "hand_line_power": ("plus.hand_line_power", 2.0),
    "image_refine_gate_deg": ("image.refine_gate_deg", 15.0),
    "tilt_bias_deg": ("plus.tilt_bias_deg", 1.25),
    "skin_sign_min": ("plus.skin_sign_min", 0.03),
    "skin_sign_cos": ("plus.skin_sign_cos", -0.5),
    "tilt_bias_z2": ("plus.tilt_bias_z2", 0.2),
    "models": ("learned.models", None),
    "fuse_gate_deg": ("fused.gate_deg", None),
}


def _leaves(obj: Any, prefix: str = "") -> dict[str, object]:
    """Every non-dataclass field of a nested config, by its dotted path."""
    out: dict[str, object] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, ThesisReading):
            out.update(_leaves(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


@pytest.mark.parametrize("flat", sorted(FLAT_DEFAULTS))
def test_every_flat_setting_keeps_its_default_in_its_method_config(flat: str) -> None:
    path, value = FLAT_DEFAULTS[flat]
    got = operator.attrgetter(path)(DirectionConfig())
    assert got == value and type(got) is type(value), (flat, path, got)


def test_the_nested_config_holds_those_settings_and_the_thesis_reading_only() -> None:
    leaves = _leaves(DirectionConfig())
    assert set(leaves) == {p for p, _ in FLAT_DEFAULTS.values()} | {"thesis.reading"}
    assert leaves["thesis.reading"] == ThesisReading("interior", "distance", "sequential", "principal", "human")


def test_configs_are_frozen_and_a_bad_thesis_search_is_named() -> None:
    cfg = DirectionConfig(method="fused")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.finger.gate_deg = 10.0
    with pytest.raises(ValueError, match=r"ThesisConfig needs n1, n2 >= 1 and sigma1, sigma2 > 0"):
        ThesisConfig(n1=0)
    with pytest.raises(ValueError, match=r"DirectionConfig.method must be one of .*got 'wrist'"):
        DirectionConfig(method="wrist")
