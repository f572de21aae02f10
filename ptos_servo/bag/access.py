"""Opening the files and directories of a bag: every OS refusal becomes one clear BagError.

A bag path can be missing, a directory where a file is expected (or the reverse), not readable
by this user, or otherwise refused by the OS; each is reported with the path and the reason in
one line (``BagNotFoundError``, ``BagFormatError`` or ``BagError``), never as a traceback.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO

from ptos_servo.bag.errors import BagError, BagFormatError, BagNotFoundError


def _refused(path: Path, exc: OSError) -> BagError:
    if isinstance(exc, FileNotFoundError):
        return BagNotFoundError(f"{path} does not exist")
    if isinstance(exc, IsADirectoryError):
        return BagFormatError(f"{path} is a directory, not a file of a bag")
    if isinstance(exc, NotADirectoryError):
        return BagFormatError(f"{path} is not a directory (a path inside it is not a bag)")
    if isinstance(exc, PermissionError):
        return BagError(f"{path} is not readable: permission denied")
    return BagError(f"{path} cannot be read: {exc.strerror or exc}")


def open_for_reading(path: Path) -> BinaryIO:
    """``open(path, "rb")``; BagError with the path and the reason if the OS refuses."""
    try:
        return open(path, "rb")  # noqa: SIM115 - the caller closes it
    except OSError as exc:
        raise _refused(path, exc) from None


def read_text(path: Path) -> str:
    """The UTF-8 text of ``path``; BagError if unreadable, BagFormatError if not UTF-8."""
    with open_for_reading(path) as stream:
        try:
            return stream.read().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise BagFormatError(f"{path}: not UTF-8 text ({exc})") from None
        except OSError as exc:
            raise _refused(path, exc) from None


def list_directory(path: Path) -> list[Path]:
    """The entries of directory ``path``; BagError if it cannot be listed."""
    try:
        return [path / name for name in os.listdir(path)]
    except OSError as exc:
        raise _refused(path, exc) from None


def exists(path: Path) -> bool:
    """Whether ``path`` exists; BagError when its directory cannot be searched (permission)."""
    try:
        os.stat(path)
    except FileNotFoundError:
        return False
    except OSError as exc:
        if isinstance(exc, NotADirectoryError):
            return False
        raise _refused(path, exc) from None
    return True
