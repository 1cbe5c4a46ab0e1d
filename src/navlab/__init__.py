"""navlab — an open-source navigation laboratory.

Simulate vehicles and their navigation sensors, and post-process simulated or real sensor logs
into Kalman-filtered and optimally smoothed estimates of position, velocity, attitude and sensor
errors. Names carry frames (Gade's notation): ``R_AB``, ``p_AB_C``, ``v_AB_C``, ``n_EB_E``.
"""

#: the package version (pyproject.toml reads it from here; no importlib.metadata at start-up)
__version__ = "0.3.0"

__all__ = ["__version__"]
