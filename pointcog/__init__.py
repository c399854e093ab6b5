"""pointcog: perception and cognition for robots that learn objects from people pointing.

Pure functions over RGB-D frames; never imports the simulator (``sim``).
"""

from pointcog.errors import PointcogError
from pointcog.types import BANDS, GroundTruth, Intrinsics, ObjectTruth, Ray, RGBDFrame, band_of

__all__ = ["BANDS", "GroundTruth", "Intrinsics", "ObjectTruth", "PointcogError", "Ray", "RGBDFrame", "band_of"]


def _version() -> str:
    """The installed distribution's version (pyproject.toml's, the one place it is written)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pointcog")
    except PackageNotFoundError:  # a checkout on sys.path, never installed
        return "0+unknown"


__version__ = _version()


def __getattr__(name: str):  # lazy: the pipeline pulls in open3d and scipy, the types do not
    if name in ("Pipeline", "PipelineConfig", "Perception"):
        from pointcog import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'pointcog' has no attribute {name!r}")
