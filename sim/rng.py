"""Named, seeded random streams.

Every random choice in ``sim`` takes a ``numpy.random.Generator`` made here from
an explicit seed and a stream name, so adding a draw to one stream (say the
human's clothes) never shifts the draws of another (say the sensor noise).
"""

from __future__ import annotations

import zlib

import numpy as np


def stream(seed: int, *names: str | int) -> np.random.Generator:
    """A generator that depends only on ``seed`` and the stream ``names``."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    keys = [int(seed)]
    for name in names:
        keys.append(int(name) if isinstance(name, (int, np.integer)) else zlib.crc32(str(name).encode()))
    return np.random.default_rng(np.random.SeedSequence(keys))
