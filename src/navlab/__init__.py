"""navlab — an open-source navigation laboratory.

Simulate vehicles and their navigation sensors, and post-process simulated or real sensor logs
into Kalman-filtered and optimally smoothed estimates of position, velocity, attitude and sensor
errors. Names carry frames (Gade's notation): ``R_AB``, ``p_AB_C``, ``v_AB_C``, ``n_EB_E``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("navlab")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
