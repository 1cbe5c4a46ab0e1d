"""Messages for the validated YAML schemas (scenario, estimator and one-click configurations):
one line per problem, each naming its key path."""

from __future__ import annotations

from pydantic import ValidationError

__all__ = ["format_validation_errors"]


def format_validation_errors(exc: ValidationError, source: str, what: str, doc: str) -> str:
    """``<source>: N problem(s) in the <what>:`` then ``  <key.path>: <message>`` per problem;
    unknown keys point to ``doc`` for the spelling."""
    lines = [f"{source}: {exc.error_count()} problem(s) in the {what}:"]
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = f"unknown key (check its spelling against {doc})"
        elif err["type"] == "missing":
            msg = "required key is missing"
        lines.append(f"  {loc}: {msg}")
    return "\n".join(lines)
