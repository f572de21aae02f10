"""The bag I/O core's errors, defined in :mod:`ptos_servo.errors` (the one exception tree);
re-exported here for the bag modules that import them from ``ptos_servo.bag.errors``."""

from __future__ import annotations

from ptos_servo.errors import (
    BagError,
    BagFormatError,
    BagNotFoundError,
    BagWarning,
    BagWriteError,
    UnknownTypeError,
)

__all__ = ["BagError", "BagFormatError", "BagNotFoundError", "BagWarning", "BagWriteError", "UnknownTypeError"]
