"""``ptos ARGS`` called in the test's own process (helpers, not tests).

:func:`ptos` runs :func:`ptos_servo.cli.main.main` with its output captured, and returns what
a ``subprocess.run(..., capture_output=True, text=True)`` of the command would: a command's
exit status, stdout and stderr without a cold Python process per call. A test whose subject
is the process itself (the console scripts, signals, exit codes of a killed child, a
dropped privilege) starts one instead.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
from pathlib import Path


def ptos(*args: object, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``ptos ARGS`` in this process (from ``cwd``, default the present one): its exit
    status and the text it wrote to stdout and stderr."""
    from ptos_servo.cli.main import main

    words = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    previous = Path.cwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main(words)
            except SystemExit as exc:  # argparse's usage errors
                status = exc.code if isinstance(exc.code, int) else 1
    finally:
        os.chdir(previous)
    return subprocess.CompletedProcess(["ptos", *words], status, out.getvalue(), err.getvalue())
