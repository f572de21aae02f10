"""Point the ROS 2 wheels' CMake exports at this interpreter and environment.

The ``ros-jazzy-*`` wheels on PyPI were built under ``/opt/python/cp311-cp311``; 
their CMake export files and ament ``parent_prefix_path`` markers still name that prefix,
and a rosidl build then fails on "includes non-existent path".  This rewrites, under
``<venv>/share``:

* ``/opt/python/cp311-cp311/include/python3.11`` -> this interpreter's include directory,
* ``/opt/python/cp311-cp311/lib/python3.11/site-packages`` -> this environment's
  site-packages (numpy's include directory lives there),
* any other ``/opt/python/cp311-cp311`` -> the environment's root.

Idempotent: a second run finds nothing to change.  Run it with the venv's Python.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

FOREIGN_PREFIX = "/opt/python/cp311-cp311"


def replacements() -> list[tuple[str, str]]:
    """The (foreign, local) path pairs, most specific first."""
    include = sysconfig.get_paths()["include"]
    purelib = sysconfig.get_paths()["purelib"]
    return [
        (f"{FOREIGN_PREFIX}/include/python3.11", include),
        (f"{FOREIGN_PREFIX}/lib/python3.11/site-packages", purelib),
        (FOREIGN_PREFIX, sys.prefix),
    ]


def fix_tree(share: Path) -> int:
    """Rewrite every text file below ``share`` naming the foreign prefix; return the count."""
    changed = 0
    pairs = replacements()
    for path in share.rglob("*"):
        if not path.is_file() or path.is_symlink():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        if FOREIGN_PREFIX not in text:
            continue
        for old, new in pairs:
            text = text.replace(old, new)
        path.write_text(text, encoding="utf-8")
        changed += 1
    return changed


def main() -> int:
    if sys.prefix == sys.base_prefix:
        print("fix_wheel_prefix: run this with the virtual environment's python", file=sys.stderr)
        return 2
    count = fix_tree(Path(sys.prefix) / "share")
    print(f"fix_wheel_prefix: {count} file(s) pointed at {sys.prefix}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
