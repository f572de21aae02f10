"""Errors of the bag I/O core; all derive from :class:`ptos_servo.errors.BagError`."""

from __future__ import annotations

from ptos_servo.errors import BagError


class BagNotFoundError(BagError):
    """The bag path, or a file its metadata.yaml lists, does not exist."""


class BagFormatError(BagError):
    """A file is not a readable MCAP / metadata.yaml (truncated, corrupt, wrong version)."""


class UnknownTypeError(BagError):
    """A message type has no installed ``.msg`` definition and no schema in the bag."""


class BagWriteError(BagError):
    """The bag cannot be written (output exists, topic not registered, writer closed)."""
