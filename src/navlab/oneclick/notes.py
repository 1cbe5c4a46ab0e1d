"""Notes of the one-click pipeline: what a step repaired or found that the user should know."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from navlab.errors import InputError

__all__ = ["Note", "OneClickError"]


class OneClickError(InputError):
    """A one-click step cannot go on; the message names the configuration key and the file."""


@dataclass(frozen=True)
class Note:
    """One warning: the ``step`` (``import``, ``time``, ``wild points``, ``estimator`` …), the
    ``stream`` concerned and the ``message``."""

    step: str
    stream: str
    message: str

    def as_dict(self) -> dict[str, str]:
        return asdict(self)

    def __str__(self) -> str:
        return f"{self.step}: {self.stream}: {self.message}"
