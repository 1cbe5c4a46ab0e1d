"""navlab — an open-source navigation laboratory.

Simulate vehicles and their navigation sensors, and post-process simulated or real sensor logs
into Kalman-filtered and optimally smoothed estimates of position, velocity, attitude and sensor
errors. Names carry frames (Gade's notation): ``R_AB``, ``p_AB_C``, ``v_AB_C``, ``n_EB_E``.

Compiled kernels (numba, ``cache=True``) are cached outside the source tree: in
``NUMBA_CACHE_DIR`` if it is set, else in the user cache folder (:func:`numba_cache_dir`). The
variable is set here, before any navlab module imports numba; a program that imported numba
before navlab keeps numba's own setting.
"""

import os
import sys
from pathlib import Path

#: the package version (pyproject.toml reads it from here; no importlib.metadata at start-up)
__version__ = "0.3.0"

__all__ = ["__version__", "numba_cache_dir"]


def numba_cache_dir() -> Path:
    """The default numba cache folder: ``<user cache>/navlab/numba``, with the user cache
    ``%LOCALAPPDATA%`` on Windows, ``~/Library/Caches`` on macOS and ``$XDG_CACHE_HOME`` (default
    ``~/.cache``) elsewhere."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local"
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "navlab" / "numba"


if not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = str(numba_cache_dir())
