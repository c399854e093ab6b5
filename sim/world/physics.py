"""The one wrapper that owns a PyBullet client.

Physics and collision queries run in PyBullet (DIRECT mode, never a GUI); every
call passes this client's id, bodies are registered by name, and ``close`` is
idempotent. Rendering is not done here (see ``sim.sensor.render``).
"""

from __future__ import annotations

import numpy as np
import pybullet as p


class World:
    """A PyBullet physics client with named bodies and a floor at z = 0."""

    def __init__(self, time_step: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        self._client: int | None = p.connect(p.DIRECT)
        if self._client < 0:
            raise RuntimeError("could not start a PyBullet DIRECT client")
        self.time_step, self.gravity = time_step, gravity
        self.bodies: dict[str, int] = {}
        self._setup()

    def _setup(self) -> None:
        p.setGravity(0, 0, self.gravity, physicsClientId=self.client)
        p.setTimeStep(self.time_step, physicsClientId=self.client)
        self.bodies = {}
        floor_shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        self.add_body("floor", p.createMultiBody(0, floor_shape, physicsClientId=self.client))

    def reset(self) -> None:
        """Remove every body and start again with just the floor, as a new World would be
        (``resetSimulation``: about 1 ms, against 15-30 ms to connect and disconnect a client)."""
        p.resetSimulation(physicsClientId=self.client)
        self._setup()

    @property
    def client(self) -> int:
        if self._client is None:
            raise RuntimeError("this World is closed")
        return self._client

    @property
    def closed(self) -> bool:
        return self._client is None

    def add_body(self, name: str, body_id: int) -> int:
        if name in self.bodies:
            raise ValueError(f"a body named {name!r} already exists in this world")
        self.bodies[name] = body_id
        return body_id

    def body(self, name: str) -> int:
        try:
            return self.bodies[name]
        except KeyError:
            raise KeyError(f"no body named {name!r}; bodies: {sorted(self.bodies)}") from None

    def pose(self, name: str) -> np.ndarray:
        """4x4 world pose of a body's base."""
        pos, quat = p.getBasePositionAndOrientation(self.body(name), physicsClientId=self.client)
        T = np.eye(4)
        T[:3, :3] = np.array(p.getMatrixFromQuaternion(quat, physicsClientId=self.client)).reshape(3, 3)
        T[:3, 3] = pos
        return T

    def set_pose(self, name: str, position: np.ndarray, yaw: float) -> None:
        quat = p.getQuaternionFromEuler([0.0, 0.0, float(yaw)], physicsClientId=self.client)
        p.resetBasePositionAndOrientation(self.body(name), [float(v) for v in position], quat, physicsClientId=self.client)

    def contacts(self, name: str, margin: float = 0.0) -> list[str]:
        """Names of the bodies (floor excluded) within ``margin`` metres of body ``name``."""
        me = self.body(name)
        hits = []
        for other, other_id in self.bodies.items():
            if other in (name, "floor"):
                continue
            if p.getClosestPoints(me, other_id, margin, physicsClientId=self.client):
                hits.append(other)
        return hits

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)

    def close(self) -> None:
        """Disconnect the client; safe to call twice."""
        if self._client is not None:
            try:
                p.disconnect(physicsClientId=self._client)
            finally:
                self._client = None
                self.bodies = {}

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; tests check explicit close
        try:
            self.close()
        except Exception:
            pass
