"""What every pipeline stage returns.

Each stage is one module with a ``run(input, config)`` entry and a frozen
result dataclass derived from :class:`StageResult`: ``found`` says whether the
stage produced something, ``reason`` says why not (a blank, NaN or tiny frame,
no hand, no segment, no object in either cone, unrecognised ...), and ``ms``
is how long the stage took. No stage raises on a frame that is merely empty.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class StageResult:
    found: bool
    reason: str = ""
    ms: float = 0.0


class Stopwatch:
    """``with Stopwatch() as sw: ...`` then ``sw.ms``: wall time of the block in milliseconds."""

    def __init__(self) -> None:
        self.ms = 0.0
        self._t0 = 0.0

    def __enter__(self) -> Stopwatch:
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.ms = (time.perf_counter() - self._t0) * 1e3


@contextmanager
def timed() -> Iterator[Stopwatch]:
    with Stopwatch() as sw:
        yield sw
