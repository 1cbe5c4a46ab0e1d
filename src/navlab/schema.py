"""The YAML schemas (scenario, estimator and one-click configurations): reading a YAML file
(:func:`read_yaml_file`: missing, folder, binary, not UTF-8, syntax errors and duplicate keys
each a message naming the file and line) and the one message format of validation errors (a line per
problem with its key path, :func:`format_validation_errors`)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from navlab.yamlfile import DuplicateKeyError, load_yaml

__all__ = ["format_validation_errors", "parse_yaml", "read_yaml_file", "validation_lines"]

# error types whose message does not show the value the user gave
_ECHO = ("literal_error", "enum", "float_parsing", "int_parsing", "bool_parsing",
         "finite_number", "greater_than", "greater_than_equal", "less_than",
         "less_than_equal", "int_from_float", "string_type", "dict_type", "list_type",
         "tuple_type", "model_type", "float_type", "int_type", "bool_type", "value_error")


def _value(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


_BUILTIN_TAGS = {"str", "int", "float", "bool", "list", "dict", "tuple", "none"}


def _merge_unions(errors: list[dict]) -> list[dict]:
    """One problem per union field instead of one per member: pydantic reports each member of
    ``str | Model`` under its own tag (``imu.spec.str``, ``imu.spec.ImuSpec.gyro.white``); keep
    the members whose error goes deeper than a type mismatch (else one merged line), without
    the tags."""
    siblings: dict[tuple, set] = {}
    for e in errors:
        for i in range(len(e["loc"])):
            siblings.setdefault(tuple(e["loc"][:i]), set()).add(str(e["loc"][i]))
    unions = {p for p, nxt in siblings.items()
              if len(nxt) > 1 and (nxt & _BUILTIN_TAGS or any("[" in n for n in nxt))}
    out: list[dict] = []
    groups: dict[tuple, list[dict]] = {}
    for e in errors:
        loc = tuple(e["loc"])
        p = next((loc[:i] for i in range(len(loc)) if loc[:i] in unions), None)
        if p is None:
            out.append(e)
        else:
            if p not in groups:
                groups[p] = []
                out.append({"union": p})
            groups[p].append(e)
    merged: list[dict] = []
    for e in out:
        if "union" not in e:
            merged.append(e)
            continue
        p = e["union"]
        errs = groups[p]
        deep = [x for x in errs if not x["type"].endswith("_type")]
        if deep:
            merged += [{**x, "loc": p + tuple(x["loc"][len(p) + 1:])} for x in deep]
        else:
            msgs = list(dict.fromkeys(x["msg"].removeprefix("Input should be ") for x in errs))
            merged.append({**errs[0], "loc": p, "msg": "Input should be " + " or ".join(msgs)})
    return merged


def validation_lines(exc: ValidationError, doc: str, prefix: str = "") -> list[str]:
    """``  <prefix><key.path>: <message>`` per problem of ``exc``, with the value given when
    the message does not show it; unknown keys point to ``doc`` for the spelling; no internal
    class names (union members, ``instance of <Model>``)."""
    lines = []
    for err in _merge_unions(exc.errors()):
        loc = prefix + ".".join(str(p) for p in err["loc"]) if err["loc"] else \
            (prefix.rstrip(".") or "(top level)")
        msg = re.sub(r" or instance of \w+", "", err["msg"].removeprefix("Value error, "))
        if err["type"] == "extra_forbidden":
            msg = f"unknown key (check its spelling against {doc})"
        elif err["type"] == "missing":
            msg = "required key is missing"
        elif (err["type"] in _ECHO and "input" in err and not isinstance(err["input"], dict)
              and not re.search(r"\bgot\b", msg) and str(err["input"]) not in msg):
            msg = f"{msg}, got {_value(err['input'])}"
        lines.append(f"  {loc}: {msg}")
    return lines


def format_validation_errors(exc: ValidationError, source: str, what: str, doc: str) -> str:
    """``<source>: N problem(s) in the <what>:`` then ``  <key.path>: <message>`` per problem
    (:func:`validation_lines`)."""
    lines = validation_lines(exc, doc)
    return "\n".join([f"{source}: {len(lines)} problem(s) in the {what}:", *lines])


def parse_yaml(text: str, source: str) -> Any:
    """The YAML document ``text`` (:func:`navlab.yamlfile.load_yaml`: safe types, no duplicate
    keys); ``ValueError`` naming ``source``, the line and the column of a syntax error or a
    key given twice."""
    try:
        return load_yaml(text)
    except DuplicateKeyError as exc:
        raise ValueError(f"{source}: line {exc.line}, column {exc.column}: {exc.reason}"
                         ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        what = exc.problem or exc.context or "syntax error"
        raise ValueError(f"{source}: not valid YAML{where}: {what}") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{source}: not valid YAML: {exc}") from None


def read_yaml_file(path: str | Path, what: str, error: type[Exception] = ValueError
                   ) -> tuple[Any, str]:
    """``(data, text)`` of the YAML file ``path`` (a ``what``: "scenario", "configuration").

    Raises ``error`` naming the file for a missing file, a folder, an HDF5 or other binary
    file, text that is not UTF-8 (a UTF-8 byte-order mark is accepted), a syntax error or a
    duplicate key (with line and column)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a {what} file") from None
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if raw.startswith(b"\x89HDF"):
        raise error(f"{path}: is an HDF5 file (a navlab dataset or result?), not a YAML "
                    f"{what}")
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error(f"{path}: is UTF-16 text; save the {what} as UTF-8")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start}: {raw[exc.start]:#04x}); a "
                    f"{what} is a YAML text file saved as UTF-8") from None
    if "\x00" in text:
        raise error(f"{path}: is a binary file (NUL bytes), not a YAML {what}")
    try:
        data = parse_yaml(text, str(path))
    except ValueError as exc:
        raise error(str(exc)) from None
    return data, text
