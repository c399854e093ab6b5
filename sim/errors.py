"""The one base class of the simulator's errors (scenes, scene sets and datasets being written, the renderer, the
body asset, runs, view sampling), itself a :class:`pointcog.errors.PointcogError`, so that the command line catches
every error of either package as one class."""

from __future__ import annotations

from pointcog.errors import PointcogError


class SimError(PointcogError):
    """An error the simulator raises on a scene, file or setting it cannot use; the message says what to change."""


__all__ = ["SimError"]
