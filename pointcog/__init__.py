"""pointcog: perception and cognition for robots that learn objects from people pointing.

Pure functions over RGB-D frames; never imports the simulator (``sim``).
"""

from pointcog.errors import PointcogError

__all__ = ["BANDS", "GroundTruth", "Intrinsics", "ObjectTruth", "PointcogError", "Ray", "RGBDFrame", "band_of"]


def _version() -> str:
    """The installed distribution's version (pyproject.toml's, the one place it is written)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pointcog")
    except PackageNotFoundError:  # a checkout on sys.path, never installed
        return "0+unknown"


_TYPES = ("BANDS", "GroundTruth", "Intrinsics", "ObjectTruth", "Ray", "RGBDFrame", "band_of")


def __getattr__(name: str):  # lazy: importing the package (the command line's start) loads no numpy
    if name == "__version__":
        return _version()
    if name in _TYPES:
        from pointcog import types

        return getattr(types, name)
    if name in ("Pipeline", "PipelineConfig", "Perception"):  # open3d and scipy besides
        from pointcog import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'pointcog' has no attribute {name!r}")
