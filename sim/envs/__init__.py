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

#: id -> entry point
ENV_IDS: dict[str, str] = {
    "pointcog/PointAndLearn-v0": "sim.envs.point_and_learn:PointAndLearnEnv",
    "pointcog/PointingDirection-v0": "sim.envs.pointing_direction:PointingDirectionEnv",
}
#: id -> the most steps an episode with the default settings takes (the env ends it then itself):
#: PointAndLearn 3 rounds of at most 200 steps, PointingDirection 10 steps. gym.make's TimeLimit uses it;
#: with longer settings (n_rounds, max_round_steps, max_steps) pass gym.make a max_episode_steps to match.
MAX_EPISODE_STEPS: dict[str, int] = {
    "pointcog/PointAndLearn-v0": 3 * 200,
    "pointcog/PointingDirection-v0": 10,
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, disable_env_checker=False, max_episode_steps=MAX_EPISODE_STEPS[env_id])


register_envs()

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "PointAndLearnEnv", "PointingDirectionEnv", "register_envs"]
