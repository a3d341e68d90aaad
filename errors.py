"""Typed exceptions shared by every package.

The library raises these with a message a user can act on; ``cli.py`` turns any of them into
one line on stderr and exit code 2. Each package subclasses :class:`QuadavoidError`
(``CalibrationError``, ``ReconstructionError``, …) so callers can catch one stage's failures.
"""


class QuadavoidError(Exception):
    """Base class of every error the library raises on bad input or a failed computation."""


class InputError(QuadavoidError):
    """A file or argument the user gave cannot be used (missing, unreadable, wrong shape)."""


class OptionsError(QuadavoidError, ValueError):
    """An options dataclass holds a value it cannot use.

    Raised from ``__post_init__`` with the field's name and the value
    (``baseline_m must be > 0, got -1``); :attr:`field` names the field so that the CLI can
    name the flag it came from. Also a ``ValueError``, so callers that caught the old untyped
    errors keep working.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f"{field} {message}")
        self.field = field
        self.detail = message


class OutputExistsError(QuadavoidError):
    """An output path already exists and overwriting it was not asked for."""


class DependencyError(QuadavoidError):
    """An optional or system dependency is missing; the message names the fix."""
