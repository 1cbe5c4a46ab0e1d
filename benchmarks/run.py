"""Run navlab's benchmarks: ``python benchmarks/run.py [-k PATTERN] [--json FILE]``.

Each ``bench_*.py`` beside this file defines ``run() -> list[Row]``; figures are ratios to a
baseline measured in the same run (see ``harness.py``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from harness import Row, print_rows  # noqa: E402


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-k", default="", help="only benchmark files whose name contains this")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON to this file")
    args = ap.parse_args(argv)
    rows: list[Row] = []
    for path in sorted(HERE.glob("bench_*.py")):
        if args.k in path.stem:
            print(f"running {path.name} ...", flush=True)
            rows.extend(load(path).run())
    print_rows(rows)
    if args.json:
        args.json.write_text(
            json.dumps([r.__dict__ | {"speedup": r.speedup} for r in rows], indent=2)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
