"""Find the built workspace and give a process the paths a sourced ROS workspace would.

On a machine with ROS 2 Jazzy installed, ``source install/setup.bash`` puts ``ptos_msgs``
on the Python path, its libraries on ``LD_LIBRARY_PATH`` and its prefix on
``AMENT_PREFIX_PATH``. In this project's ``.venv`` (ROS from PyPI wheels) nobody sources
anything, so the ``ptos`` program calls :func:`ensure_environment` first: when ``ptos_msgs`` cannot be
found it re-executes the same command once with the workspace's paths added. Library
paths must be in the environment before the dynamic loader starts, hence the re-exec.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

#: Set in the re-executed process so that a broken workspace cannot loop.
GUARD_VARIABLE = "PTOS_WORKSPACE_ENV"

INTERFACE_PACKAGE = "ptos_msgs"


def repository_root() -> Path:
    """The source checkout this package was imported from (editable install)."""
    return Path(__file__).resolve().parent.parent


def install_base(root: Path | None = None) -> Path:
    """The colcon install base of the workspace (``<root>/install``)."""
    return (root or repository_root()) / "install"


#: The paper's parameter files (controller, simulator) every run starts from.
DEFAULT_CONFIGS = ("ptos_paper.yaml", "pmsm_60cb020c.yaml")

#: Controller files added after :data:`DEFAULT_CONFIGS` when the controller faces a simulated
#: plant with more dynamics than the paper's model (1): the PMSM's drive model (current-loop
#: lag tau_i, current deficit kappa_i, encoder resolution; config/ptos_pmsm_drive.yaml). The
#: double integrator is the paper's model itself: nothing added (Table 2 bit-identical).
PLANT_CONFIGS: dict[str, tuple[str, ...]] = {
    "pmsm": ("ptos_pmsm_drive.yaml",),
    # the PMSM behind an emulated CiA 402 drive: its drive model, the bus's input delay T and
    # the master's settings (virtual bus, emulated drive)
    "canopen": ("ptos_pmsm_drive.yaml", "canopen.yaml"),
}


def config_dir() -> Path:
    """The checkout's ``config/`` (the paper's parameter files)."""
    return repository_root() / "config"


def default_configs(plant: str | None = None) -> list[Path]:
    """The default parameter files: the paper's (:data:`DEFAULT_CONFIGS`), then for
    ``plant`` (``"pmsm"``, ``"double_integrator"``; None: the paper's only) its
    :data:`PLANT_CONFIGS`; from the checkout's ``config/``, else the installed
    ``share/ptos_servo/config``; [] when neither has them."""
    names = DEFAULT_CONFIGS + PLANT_CONFIGS.get(plant or "", ())
    for base in (config_dir(), Path(sys.prefix) / "share" / "ptos_servo" / "config"):
        found = [base / name for name in names if (base / name).is_file()]
        if found:
            return found
    return []


def _python_dir() -> str:
    return f"python{sys.version_info.major}.{sys.version_info.minor}"


#: The package running from this source tree: its installed copy must not shadow the source.
SOURCE_PACKAGE = "ptos_servo"


def workspace_environment(
    base: Path, environ: dict[str, str], *, shadowed: tuple[str, ...] = (SOURCE_PACKAGE,)
) -> dict[str, str]:
    """Return ``environ`` extended with the paths of every package under ``base``.

    Mirrors what colcon's ``setup.bash`` exports: ``AMENT_PREFIX_PATH``,
    ``CMAKE_PREFIX_PATH``, ``PYTHONPATH`` (``lib/pythonX.Y/site-packages``) and
    ``LD_LIBRARY_PATH`` (``lib``) of each package prefix. The Python path of the packages
    in ``shadowed`` is left out: ``ptos`` runs from the source tree (editable install), and
    colcon's copy under ``install/`` would otherwise hide every edit until the next build.
    """
    env = dict(environ)
    prefixes = sorted(p for p in base.iterdir() if (p / "share").is_dir()) if base.is_dir() else []

    def extend(name: str, parts: list[str]) -> None:
        existing = [p for p in env.get(name, "").split(os.pathsep) if p]
        env[name] = os.pathsep.join(parts + [p for p in existing if p not in parts])

    extend("AMENT_PREFIX_PATH", [str(p) for p in prefixes] + [sys.prefix])
    extend("CMAKE_PREFIX_PATH", [str(p) for p in prefixes])
    extend("PYTHONPATH", [str(p / "lib" / _python_dir() / "site-packages")
                          for p in prefixes if p.name not in shadowed])
    extend("LD_LIBRARY_PATH", [str(p / "lib") for p in prefixes])
    return env


def ensure_environment() -> None:
    """Re-execute the running command (``sys.orig_argv``) with the workspace paths if
    ``ptos_msgs`` is missing. Only for a program's entry point
    (:func:`ptos_servo.cli.main.program`): it replaces the process.

    Does nothing when ``ptos_msgs`` is importable (a sourced workspace, a system install),
    or after one re-exec (``PTOS_WORKSPACE_ENV`` is set), or when no workspace is built;
    then the command runs on and reports a missing ``ptos_msgs`` where it needs it.
    """
    if os.environ.get(GUARD_VARIABLE) or importlib.util.find_spec(INTERFACE_PACKAGE):
        return
    base = install_base()
    if not (base / INTERFACE_PACKAGE).is_dir():
        return
    env = workspace_environment(base, dict(os.environ))
    env[GUARD_VARIABLE] = str(base)
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, sys.orig_argv, env)


def main(argv: list[str] | None = None) -> int:
    """``python -m ptos_servo.workspace CMD [ARG...]``: run CMD with the workspace's paths."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m ptos_servo.workspace CMD [ARG...]", file=sys.stderr)
        return 2
    env = dict(os.environ)
    if not importlib.util.find_spec(INTERFACE_PACKAGE):
        env = workspace_environment(install_base(), env)
        env[GUARD_VARIABLE] = str(install_base())
    os.execvpe(args[0], args, env)
    return 127  # not reached


if __name__ == "__main__":
    raise SystemExit(main())
