"""Gymnasium environments of the pointcog testbed, registered here and nowhere else.

    import gymnasium as gym
    import sim.envs  # registers the ids below
    env = gym.make("pointcog/PointAndLearn-v0", width=320, height=240)

or, without the import, ``gym.make("sim.envs:pointcog/PointAndLearn-v0")``.

=================================  ===========================================================
id                                 what
=================================  ===========================================================
``pointcog/PointAndLearn-v0``      the closed loop: recognise the pointed object or learn it
``pointcog/PointingDirection-v0``  answer the 3D pointing direction from the robot's view
=================================  ===========================================================
"""

from __future__ import annotations

import gymnasium as gym

from sim.envs.point_and_learn import PointAndLearnEnv
from sim.envs.pointing_direction import PointingDirectionEnv

#: id -> (entry point, default kwargs)
ENV_IDS: dict[str, str] = {
    "pointcog/PointAndLearn-v0": "sim.envs.point_and_learn:PointAndLearnEnv",
    "pointcog/PointingDirection-v0": "sim.envs.pointing_direction:PointingDirectionEnv",
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, disable_env_checker=False)


register_envs()

__all__ = ["ENV_IDS", "PointAndLearnEnv", "PointingDirectionEnv", "register_envs"]
