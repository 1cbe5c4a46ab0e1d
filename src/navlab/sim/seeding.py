"""Independent, reproducible random streams per sensor (and per error process) from one seed.

``sensor_rng(master_seed, "imu")`` builds ``np.random.SeedSequence(master_seed,
spawn_key=(key("imu"),))``: the stream of a sensor depends only on the master seed and its own
name, so adding, removing or reordering sensors never changes the numbers another sensor gets.
``key`` is a stable 64-bit hash of the UTF-8 name (the first 8 bytes of its SHA-256), identical
across runs, platforms and Python versions (unlike ``hash()``, which is salted per process).
Extra names select sub-streams, e.g. ``sensor_rng(seed, "imu", "gyro_white")``.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["name_key", "sensor_rng", "sensor_seed_sequence"]


def name_key(name: str) -> int:
    """Stable 64-bit integer key of ``name``: the first 8 bytes (big endian) of SHA-256(UTF-8)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"stream name must be a non-empty string, got {name!r}")
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "big")


def sensor_seed_sequence(master_seed: int, name: str, *sub: str) -> np.random.SeedSequence:
    """``SeedSequence`` of the stream ``name`` (optionally the sub-stream ``sub``) of a run."""
    if isinstance(master_seed, bool) or not isinstance(master_seed, int | np.integer):
        raise ValueError(f"master_seed must be an integer, got {master_seed!r}")
    if master_seed < 0:
        raise ValueError(f"master_seed must be non-negative, got {master_seed}")
    keys = tuple(name_key(n) for n in (name, *sub))
    return np.random.SeedSequence(int(master_seed), spawn_key=keys)


def sensor_rng(master_seed: int, name: str, *sub: str) -> np.random.Generator:
    """Random generator (PCG64) of sensor ``name`` (and sub-stream ``sub``) for ``master_seed``."""
    return np.random.Generator(np.random.PCG64(sensor_seed_sequence(master_seed, name, *sub)))
