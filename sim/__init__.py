"""sim: the simulated world (Turtlebot, Kinect, pointing human, floor objects), scenes and CLI."""

import os as _os

# OpenBLAS's idle threads spin (yielding) for about 0.1 s after each call before they sleep; the simulator
# makes many small BLAS calls, so the spinning takes a core from the other dataset worker, the PNG thread or
# llvmpipe. 2**4 cycles lets them sleep at once. Read when numpy loads OpenBLAS, so only effective before
# that (the command line imports this package first); it changes no result (the thread count stays).
_os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")

from sim.errors import SimError  # noqa: E402

__all__ = ["SimError", "__version__"]


def __getattr__(name: str):  # lazy, as pointcog's: the command line's start loads no numpy and no metadata
    if name == "__version__":
        import pointcog

        return pointcog.__version__
    raise AttributeError(f"module 'sim' has no attribute {name!r}")
