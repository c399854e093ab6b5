"""pointcog: perception and cognition for robots that learn objects from people pointing.

Pure functions over RGB-D frames; never imports the simulator (``sim``).
"""

from pointcog.types import BANDS, GroundTruth, Intrinsics, ObjectTruth, Ray, RGBDFrame, band_of

__all__ = ["BANDS", "GroundTruth", "Intrinsics", "ObjectTruth", "Ray", "RGBDFrame", "band_of"]
__version__ = "0.1.0"
