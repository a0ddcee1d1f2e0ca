"""User-facing errors.

Every problem caused by the user's input (a formula, a model file, a layout, an
environment id, a command-line argument) raises a subclass of :class:`DeepqsqError`.
The command line prints its message on one line and exits with status 2; library
callers can catch it as a :class:`ValueError`.
"""

from __future__ import annotations


class DeepqsqError(ValueError):
    """Base class of errors caused by bad input. The message is one line."""


class FormulaError(DeepqsqError):
    """An LTL formula that does not parse or is not LTL."""


class ModelError(DeepqsqError):
    """A malformed explicit-MDP or PRISM model."""


class LayoutError(DeepqsqError):
    """A malformed grid layout."""


class EnvError(DeepqsqError):
    """An unknown environment id or an environment that does not fit the request."""


class ConfigError(DeepqsqError):
    """An unknown, missing or ill-typed configuration key."""


class UsageError(DeepqsqError):
    """A bad command-line argument."""


def one_line(text: str) -> str:
    """Collapse a message to a single line."""
    return " ".join(str(text).split())
