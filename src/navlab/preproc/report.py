"""Report objects of the pre-processing steps: a dict view and a ``rich`` rendering."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["Report"]


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    return v


def _short(v: Any, limit: int = 8) -> str:
    if isinstance(v, list | tuple | np.ndarray):
        v = list(np.asarray(v).tolist()) if isinstance(v, np.ndarray) else list(v)
        s = ", ".join(_short(x) for x in v[:limit])
        return f"[{s}{', …' if len(v) > limit else ''}] ({len(v)})"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


@dataclasses.dataclass
class Report:
    """Base of all pre-processing reports (dataclasses of plain values and arrays).

    ``as_dict()`` gives JSON-ready plain Python; printing with ``rich`` shows a two-column table.
    """

    step: str = ""

    def as_dict(self) -> dict[str, Any]:
        """All fields as plain Python (lists instead of arrays)."""
        return _plain(self)

    def __rich__(self) -> Any:
        from rich.table import Table

        tab = Table(title=f"navlab.preproc: {self.step}", show_header=False)
        tab.add_column("item", style="cyan")
        tab.add_column("value")
        for f in dataclasses.fields(self):
            if f.name != "step":
                tab.add_row(f.name, _short(getattr(self, f.name)))
        return tab

    def __str__(self) -> str:
        lines = [f"{self.step}:"]
        lines += [f"  {f.name}: {_short(getattr(self, f.name))}"
                  for f in dataclasses.fields(self) if f.name != "step"]
        return "\n".join(lines)
