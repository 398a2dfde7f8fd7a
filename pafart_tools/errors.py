"""One error per role; the CLI turns any of them into one line on stderr and exit status 2."""

from __future__ import annotations

__all__ = ["ConfigError", "LogError", "NotAPafartLog", "OutputError", "PafartError",
           "ScenarioError"]


class PafartError(Exception):
    """Base of every error the library raises on bad input."""


class ConfigError(PafartError):
    """A parameter or option has a bad name or value."""


class ScenarioError(PafartError):
    """A scenario file is malformed: the message names the file and the key path."""


class LogError(PafartError):
    """A log file is missing, damaged or of an unknown format."""


class NotAPafartLog(LogError):
    """A readable MCAP file that this tool did not write (no ``pafart`` metadata record)."""


class OutputError(PafartError):
    """An output cannot be written where asked (a directory, a concurrent writer, ...)."""
