"""The one YAML loader of navlab: PyYAML's safe loader, refusing duplicate mapping keys.

YAML says the keys of a mapping are unique, but PyYAML keeps the last of two equal keys
silently — a configuration with ``rate_hz`` given twice would run with whichever came last.
:func:`load_yaml` raises :class:`DuplicateKeyError` (a ``yaml.YAMLError``, so callers that
catch YAML errors catch it too) naming the line and column of the second key, the first
key's line and the key path. Merge keys (``<<: *base``) may still be overridden: that is
what they are for.
"""

from __future__ import annotations

from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, SequenceNode

__all__ = ["DuplicateKeyError", "load_yaml"]

_MERGE = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.YAMLError):
    """A key given twice in one YAML mapping; ``line``/``column`` (1-based) of the second."""

    def __init__(self, key: str, path: str, line: int, column: int, first_line: int) -> None:
        self.key, self.path = key, path
        self.line, self.column, self.first_line = line, column, first_line
        where = f" in '{path}'" if path else ""
        self.reason = (f"duplicate key {key!r}{where} (first given on line {first_line}); "
                       "give each key once")
        super().__init__(f"line {line}, column {column}: {self.reason}")


def _check_unique(node: Node, path: str, seen: set[int]) -> None:
    if id(node) in seen:  # an alias to a node already checked
        return
    seen.add(id(node))
    if isinstance(node, MappingNode):
        first: dict[tuple[str, str], int] = {}
        for k, v in node.value:
            sub = path
            if k.tag != _MERGE and isinstance(k.value, str):
                ident = (k.tag, k.value)
                if ident in first:
                    raise DuplicateKeyError(k.value, path, k.start_mark.line + 1,
                                            k.start_mark.column + 1, first[ident])
                first[ident] = k.start_mark.line + 1
                sub = f"{path}.{k.value}" if path else k.value
            _check_unique(v, sub, seen)
    elif isinstance(node, SequenceNode):
        for i, v in enumerate(node.value):
            _check_unique(v, f"{path}[{i}]", seen)


def load_yaml(text: str) -> Any:
    """The Python value of the YAML document ``text`` (safe types only); ``None`` for an empty
    document. Raises ``yaml.YAMLError`` (:class:`DuplicateKeyError` for a repeated key)."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_unique(node, "", set())
        return loader.construct_document(node)
    finally:
        loader.dispose()
