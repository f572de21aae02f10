"""Option types several subcommands share (parsing only)."""

from __future__ import annotations

from ptos_sim.stepping import PLANTS

#: The plant names, canonical spelling (the simulator node's ``plant`` parameter values).
PLANT_CHOICES: tuple[str, ...] = PLANTS


def plant_argument(text: str) -> str:
    """``--plant`` value in its canonical spelling: ``double-integrator`` is accepted for
    ``double_integrator`` (argparse then checks it against :data:`PLANT_CHOICES`)."""
    return text.strip().replace("-", "_")
