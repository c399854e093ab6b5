"""Shared fixtures: seeded generators and simulations that always close."""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"


def load_benchmark(name: str):  # -> the module benchmarks/<name>.py
    """A script of ``benchmarks/`` imported as a module (the folder is not a package), registered under ``name``."""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


FIXTURES = Path(__file__).resolve().parent / "fixtures"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES


@pytest.fixture
def world():
    """A PyBullet world, closed after the test whatever happens."""
    from sim.world.physics import World

    w = World()
    try:
        yield w
    finally:
        w.close()


@pytest.fixture
def make_sim():
    """Factory: make_sim(scene or path) -> Simulation, closed after the test whatever happens."""
    from sim.scene.spec import Scene, load_scene
    from sim.world.simulation import Simulation

    made: list[Simulation] = []

    def factory(scene: Scene | str | Path) -> Simulation:
        if not isinstance(scene, Scene):
            scene = load_scene(scene)
        sim = Simulation(scene)
        made.append(sim)
        return sim

    yield factory
    for sim in made:
        sim.close()


@pytest.fixture
def make_env():
    """Factory: make_env(env_id, **kwargs) -> gym.make's env, closed after the test whatever happens (an env holds a
    simulation and its rendering context)."""
    import gymnasium as gym

    import sim.envs  # noqa: F401  (registers the ids)

    made: list = []

    def factory(env_id: str, **kwargs):
        env = gym.make(env_id, **kwargs)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()


@pytest.fixture(scope="module")
def demo_frame():
    """One rendered frame of scenes/demo.yaml (kinect profile), shared by a module's tests."""
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation

    with Simulation(load_scene(SCENES / "demo.yaml")) as sim:
        frame = sim.render()
        yield sim, frame


def detections_of(rows):
    """A ``pointcog.detect.Detections`` of (box, score, class) rows, as a fake detector returns them."""
    import numpy as np

    from pointcog.detect import Detections

    return Detections(
        found=True,
        boxes=np.array([r[0] for r in rows], np.float32),
        scores=np.array([r[1] for r in rows]),
        classes=tuple(r[2] for r in rows),
        ms=1.0,
    )
