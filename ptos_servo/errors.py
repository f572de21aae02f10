"""The one exception hierarchy of ptos_servo and ptos_sim.

Every error the package raises on bad input derives from :class:`PtosError`, so a caller
(the CLI, a node) can catch the family and report it in one line.
"""

from __future__ import annotations


class PtosError(Exception):
    """Base of every error ptos_servo raises deliberately."""


class ParameterError(PtosError, ValueError):
    """A parameter is missing, non-finite or outside its allowed range.

    The message names the parameter, the value and the allowed range.
    """


class BagError(PtosError):
    """A bag cannot be read or written (missing file, truncated, corrupt, unknown type)."""


class TopicNotFoundError(BagError):
    """A bag lacks a topic the caller needs (the message lists the topics it has)."""


class BagNotFoundError(BagError):
    """The bag path, or a file its metadata.yaml lists, does not exist."""


class BagFormatError(BagError):
    """A file is not a readable MCAP / metadata.yaml (truncated, corrupt, wrong version)."""


class UnknownTypeError(BagError):
    """A message type has no installed ``.msg`` definition and no schema in the bag."""


class BagWriteError(BagError):
    """The bag cannot be written (output exists, topic not registered, writer closed)."""


class BagWarning(UserWarning):
    """Data of a bag was lost (truncated file, corrupt chunk); the rest is returned. The
    ``ptos`` command prints it as one line, ``ptos: warning: ...``."""


class RunError(PtosError):
    """A run of ``ptos demo`` failed (a node exited, the run timed out, or no bag was written)."""


class UserError(PtosError):
    """An error in what the user asked for on the command line; printed as one line, exit 2.

    Defined here, not in ``ptos_servo.cli.main``: under ``python -m ptos_servo.cli.main`` that
    module is ``__main__``, and a class defined in it would exist twice.
    """
