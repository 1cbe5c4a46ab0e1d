"""Write the stored values of ``tests/test_reference_values.py`` from the navlab on the path.

    PYTHONPATH=<reference navlab>/src python tests/tools/make_reference_values.py [CASE ...]

runs each case of the test (all by default; the drive cases need ``../shared/data`` beside
this checkout) with the navlab that ``PYTHONPATH`` selects — the reference code, e.g. a checkout
of the commit to be preserved — and writes ``tests/data/reference_<case>.npz`` (the values of
the test's ``compute``, the input fingerprint, ``meta.source``: the code's git commit, and
``floor.*``: the same values on the input perturbed by one unit in the last place, the
reference's own rounding floor). The
case definitions and ``compute`` are the test's own, imported from this checkout, so the
reference code and the test agree on what was run. Afterwards the test must pass against the
same code (it is run here once per case as a check).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TESTS))

import numpy as np  # noqa: E402

import test_reference_values as T  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    names = [c.name for c in T.CASES]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cases", nargs="*", help=f"cases to write (default: all of {names})")
    args = ap.parse_args(argv)
    unknown = sorted(set(args.cases) - set(names))
    if unknown:
        ap.error(f"unknown cases {unknown}; the cases are {names}")
    source = T.source_label()
    print(f"reference code: {source}")
    for case in T.CASES:
        if args.cases and case.name not in args.cases:
            continue
        if case.realdata and not T.drive_available():
            print(f"{case.name}: skipped, drive_0708 data not found")
            continue
        tic = time.perf_counter()
        ds, cfg = case.build()
        values = {**T.fingerprint(ds), **T.compute(ds, cfg), "meta.source": np.array(source),
                  "meta.case": np.array(case.name)}
        floor = T.compute(T.perturbed(ds), cfg)  # the reference's own rounding floor
        values.update({f"floor.{k}": v for k, v in floor.items()
                       if not k.startswith(("meta.", "input."))})
        path = T.reference_path(case.name)
        np.savez_compressed(path, **values)
        bad = T.differences(T.load_reference(case.name), T.compute(ds, cfg))
        if bad:
            raise SystemExit(f"{case.name}: a second run differs from the first:\n"
                             + "\n".join(bad))
        print(f"{case.name}: {path.name} {path.stat().st_size / 1024:.0f} KB, "
              f"{time.perf_counter() - tic:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
