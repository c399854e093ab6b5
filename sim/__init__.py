"""sim: the simulated world (Turtlebot, Kinect, pointing human, floor objects), scenes and CLI."""

import os as _os

# OpenBLAS's idle threads spin (yielding) for about 0.1 s after each call before they sleep; the simulator
# makes many small BLAS calls, so the spinning takes a core from the other dataset worker, the PNG thread or
# llvmpipe. 2**4 cycles lets them sleep at once. Read when numpy loads OpenBLAS, so only effective before
# that (``pointcog`` imports this package first); it changes no result (the thread count stays).
_os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")

from pointcog import __version__  # noqa: E402  (after the environment line above: it loads numpy)
from sim.errors import SimError  # noqa: E402

__all__ = ["SimError", "__version__"]
