"""PointAndLearn's info["room"] (the robot's map of the round's walls) and the baseline orbiting inside it."""

from __future__ import annotations

import numpy as np


def test_info_room_is_the_rounds_walls_and_the_baseline_plans_inside_them(make_env) -> None:
    from sim.envs.policy import PointAndLearnBaseline
    from sim.loop.orbit import RoomBounds

    env = make_env("pointcog/PointAndLearn-v0", width=320, height=240)
    obs, info = env.reset(seed=5001)
    sx, sy = env.unwrapped._sim.scene.room.size
    assert info["room"] == (-sx / 2, -sy / 2, sx / 2, sy / 2)
    x, y, _ = info["odometry_true"]
    assert RoomBounds(*info["room"]).inside(np.array([x, y]), margin=0.2)  # the robot starts inside its map
    policy = PointAndLearnBaseline.for_env(env)
    policy.reset()
    for _ in range(12):  # perceive, look again if needed, then plan the orbit
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        if policy._orbit is not None or terminated or truncated:
            break
    assert policy.room == RoomBounds(*info["room"])
    assert policy._orbit is not None, "the baseline planned no orbit round the pointed object"
    plan = policy._orbit.follower.plan
    assert plan.room == policy.room
    views = np.array([plan.point(a) for a in plan.angles])
    assert len(views) >= 3 and policy.room.inside(views, margin=0.0).all()
