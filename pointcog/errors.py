"""The one base class of pointcog's own errors, so that a caller (the command line among them) catches one class.

Every specific error (a dataset, model, memory or bag file that is missing or wrong; the realism extra absent)
derives from :class:`PointcogError` and also from the built-in it always was (ValueError or RuntimeError), so
code that caught those still does. The simulator's errors derive from ``sim.errors.SimError``, itself a
PointcogError.
"""

from __future__ import annotations


class PointcogError(Exception):
    """An error pointcog raises on input it cannot use; its message names the file, field or value to change."""


__all__ = ["PointcogError"]
