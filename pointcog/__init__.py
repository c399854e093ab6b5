"""pointcog: perception and cognition for robots that learn objects from people pointing.

Pure functions over RGB-D frames; never imports the simulator (``sim``).
"""

from pointcog.types import BANDS, GroundTruth, Intrinsics, ObjectTruth, Ray, RGBDFrame, band_of

__all__ = ["BANDS", "GroundTruth", "Intrinsics", "ObjectTruth", "Ray", "RGBDFrame", "band_of"]
__version__ = "0.1.0"


def __getattr__(name: str):  # lazy: the pipeline pulls in open3d and scipy, the types do not
    if name in ("Pipeline", "PipelineConfig", "Perception"):
        from pointcog import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'pointcog' has no attribute {name!r}")
