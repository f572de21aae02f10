"""A logger stand-in for the pure core's log calls (helper, not a test)."""

from __future__ import annotations


class LogLines:
    """Collects (level, text) of every info/warning/error call, in order."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        self.lines.append(("info", text))

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))

    def error(self, text: str) -> None:
        self.lines.append(("error", text))
