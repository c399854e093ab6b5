"""One error base class per package: every exception class the two packages define derives from PointcogError
(the simulator's through SimError) and still from the built-in it always was."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import pointcog
import sim
from pointcog.errors import PointcogError
from sim.errors import SimError

#: modules that need an optional extra to import
OPTIONAL = ("pointcog.torch_data", "pointcog.train", "sim.loop.live", "sim.data.bag", "sim.loop.rerun_log", "pointcog.plots")


def _own_exceptions(package) -> dict[str, type]:
    found = {}
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        if info.name.startswith(OPTIONAL):
            continue
        try:
            mod = importlib.import_module(info.name)
        except ImportError:
            continue
        for name, obj in vars(mod).items():
            if inspect.isclass(obj) and issubclass(obj, Exception) and obj.__module__ == mod.__name__ and not name.startswith("_"):
                found[f"{mod.__name__}.{name}"] = obj
    return found


def test_every_pointcog_error_is_a_pointcog_error() -> None:
    errors = _own_exceptions(pointcog)
    assert {"pointcog.data.DatasetError", "pointcog.models.ModelError", "pointcog.memory.MemoryFileError"} <= set(errors)
    assert [n for n, e in errors.items() if not issubclass(e, PointcogError)] == []


def test_every_sim_error_is_a_sim_error() -> None:
    errors = _own_exceptions(sim)
    assert {"sim.scene.spec.SceneError", "sim.loop.episode.RunError", "sim.data.dataset.DatasetSpecError"} <= set(errors)
    assert [n for n, e in errors.items() if not issubclass(e, SimError)] == []
    assert issubclass(SimError, PointcogError)


@pytest.mark.parametrize(
    "cls, builtin",
    [
        ("sim.scene.spec.SceneError", ValueError),
        ("pointcog.models.ModelError", RuntimeError),
        ("pointcog.data.DatasetError", ValueError),
        ("sim.loop.episode.RunError", ValueError),
    ],
)
def test_the_specific_errors_keep_their_builtin_base(cls, builtin) -> None:
    mod, name = cls.rsplit(".", 1)
    assert issubclass(getattr(importlib.import_module(mod), name), builtin)
