"""Property tests of the envs' action check (issue 21): any value given as an action (lists of mixed
entries, NumPy arrays of any dtype and shape, scalars, strings, None) is either taken, as exactly the
numbers it holds and inside the action space, or refused with a ValueError that says what to give;
never another exception, never a string, boolean or complex number read as a number."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sim.envs.base import validate_integer_action

NVEC = np.array([5, 5, 6])  # PointAndLearn-v0's MultiDiscrete with 4 classes
NAMES = ("v level", "omega level", "answer")

ENTRIES = st.one_of(
    st.integers(-3, 8),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.complex_numbers(max_magnitude=10),
    st.text(max_size=3),
    st.binary(max_size=3),
    st.none(),
    st.sampled_from([np.int8(2), np.uint16(1), np.float16(0.5), np.float32(-0.25), np.bool_(True), np.str_("1"), np.complex64(1)]),
)
ARRAYS = hnp.arrays(
    dtype=st.sampled_from(["bool", "int8", "int64", "uint8", "uint64", "float16", "float32", "float64", "complex128", "U2", "S2", "O"]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6),
    elements=None,
)
ACTIONS = st.one_of(
    st.lists(ENTRIES, max_size=7),
    st.tuples(ENTRIES, ENTRIES, ENTRIES),
    st.lists(st.lists(ENTRIES, max_size=4), max_size=3),
    ARRAYS,
    ENTRIES,
    st.dictionaries(st.text(max_size=2), ENTRIES, max_size=3),
)
REFUSED_TYPES = (str, bytes, bool, complex, np.bool_, np.complexfloating, np.str_, np.bytes_)


def _holds_a_non_number(action: Any) -> bool:
    """Whether any entry (at any depth) is a string, boolean or complex, or an array of such a dtype."""
    if isinstance(action, np.ndarray):
        return action.dtype.kind not in "iuf"
    if isinstance(action, (list, tuple)):
        return any(_holds_a_non_number(x) for x in action)
    return isinstance(action, REFUSED_TYPES)


@settings(max_examples=50, deadline=1000)
@given(ACTIONS)
def test_an_integer_action_is_taken_exactly_or_refused_with_a_value_error(action):
    try:
        a = validate_integer_action(action, NVEC, NAMES)
    except ValueError as exc:
        assert "action" in str(exc) and len(str(exc)) < 500
        return
    assert not _holds_a_non_number(action), action
    assert a.dtype == np.int64 and a.shape == (3,)
    assert ((0 <= a) & (a < NVEC)).all()
    given_values = np.asarray(action, dtype=np.float64).reshape(-1)
    assert np.array_equal(a.astype(np.float64), given_values)


@pytest.fixture(scope="module")
def direction_env() -> Iterator[Any]:
    import gymnasium as gym

    import sim.envs  # noqa: F401

    env = gym.make("pointcog/PointingDirection-v0", max_steps=3, width=64, height=48).unwrapped
    env.reset(seed=3)
    yield env
    env.close()


@settings(max_examples=50, deadline=3000, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(ACTIONS, hnp.arrays("float64", 5, elements=st.floats(-1.2, 1.2))))
def test_a_direction_action_steps_the_env_or_is_refused_with_a_value_error(direction_env, action):
    env = direction_env
    try:
        _, reward, terminated, truncated, _ = env.step(action)
    except ValueError as exc:
        assert "action" in str(exc) and len(str(exc)) < 500
        return
    assert not _holds_a_non_number(action), action
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    assert a.shape == (5,) and (np.abs(a) <= 1.0 + 1e-6).all() and math.isfinite(reward)
    if terminated or truncated:
        env.reset(seed=3)


@pytest.mark.parametrize("action", [[[0], [0], [True]], [[np.int8(2), False, 0]], ([2], (2, [np.bool_(False)]))])
def test_a_boolean_nested_in_lists_is_refused_too(action):
    """Found by the property test: only the top-level entries were checked, and NumPy reads a boolean
    beside integers as 0 or 1."""
    with pytest.raises(ValueError, match="entries must be integers, got a (bool|bool_)"):
        validate_integer_action(action, NVEC, NAMES)


def test_a_deeply_nested_action_is_a_value_error():
    action: Any = 1
    for _ in range(100_000):
        action = [action]
    with pytest.raises(ValueError, match="action"):
        validate_integer_action(action, NVEC, NAMES)
