"""A moving start for ``init.mode: auto`` (docs/estimator.md, "Moving start: in-motion
alignment"): levelling with the velocity stream's acceleration removed, the initial velocity
from a DVL (with the lever arm's ``ω × l``) or GNSS velocity, and the heading either typed
(``init.yaw``/``sigma_yaw``) or found by **in-motion alignment** — a bank of filters.

The bank: ``N = init.in_motion_hypotheses`` copies of the estimator itself, each started at the
heading ``ψ_i = 2π i / N``, then for each stage of ``init.in_motion_refine`` (default 7, then
5) as many over ``init.in_motion_refine_span`` (1.4) of the previous winner's cells. Member
``i`` stands for "the heading lies in its cell" (width ``step``), a uniform moment-matched to a
Gaussian: σ ``step/√12``; with it the velocity ``v_N = R_NB(ψ_i) v_B`` and its correlation
with the heading error (``δv = δψ × v̂_N``). Each member runs the configured aiding streams
(ungated) over the first ``init.in_motion_duration`` (240 s). The velocity aiding makes the
heading observable while moving as it is at rest — DVL-aided gyrocompassing: a heading error
misprojects the Earth rate, the tilt drifts at ``Ω cos φ sin δψ`` and the aided velocity
sees it. The member whose innovations are the most likely (``Σ −½ (νᵀS⁻¹ν + ln det 2πS)``)
wins, and its initial state is the filter's: the main run repeats the winner's run exactly, so
no data are counted twice.

Why a bank rather than a large-heading-error (sin/cos ψ) state: it reuses the validated
error-state filter and all its models unchanged and the likelihoods give a checkable choice;
but the EKF is consistent only for heading errors ≲ 1.5° (docs/estimator.md §12: ANEES ≤ 1.1
from typed priors of σ 0.5–1.5°, up to 1.7 from σ 3°), so the last stage must hand the filter
a heading within that range with an honest σ — the cell σ matches the winner's error (the
truth is uniform in the winner's cell; a half-spacing σ was 1.7× too wide), and a window long
enough that its data outweigh the prior (σ 0.11° at 240 s against the last stage's 0.49°)
keeps the winner's choice from counting the same data twice in effect. Cost: ``N + Σ refine``
filter runs over the window, once per record.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab.processing.initial import FilterInit
from navlab.sensors.imu import ImuErrorModel

Array = NDArray[np.float64]

__all__ = ["VELOCITY_KINDS", "FilterBank"]


#: kinds whose model aids the velocity (what makes the heading observable while moving)
VELOCITY_KINDS = ("dvl_bottom_track", "dvl_beams", "gnss_velocity", "odometer", "nhc")


class FilterBank:
    """The estimator's own filter, run from several initial states (module docstring):
    ``imu_stream``, the aiding ``streams`` by name, their ``models``, the ``FilterConfig``
    ``fcfg`` and the IMU error model. ``aided``: the streams that aid the velocity."""

    def __init__(self, imu_stream: Any, streams: Mapping[str, Any], models: Any, fcfg: Any,
                 imu_model: ImuErrorModel) -> None:
        self.imu_stream, self.streams, self.models = imu_stream, dict(streams), list(models)
        self.fcfg, self.imu_model = fcfg, imu_model
        self.aided = [m.name for m in self.models
                      if getattr(self.streams.get(m.name), "kind", None) in VELOCITY_KINDS]

    def __call__(self, members: list[FilterInit], t_end: float) -> Array:
        """Log-likelihood ``Σ −½ (νᵀS⁻¹ν + ln det 2πS)`` of each member's innovations (all of
        them, ungated) when the filter runs from its initial state to ``t_end`` [s]."""
        from navlab.processing.loop import FilterLoop

        imu_w = self.imu_stream.slice(None, t_end + 1e-9)
        aid = {m.name: self.streams[m.name].slice(None, t_end + 1e-9) for m in self.models}
        cfg_w = self.fcfg.model_copy(update={"gate_prob": None, "smoother": False})
        out = np.empty(len(members))
        for i, ini in enumerate(members):
            run = FilterLoop(imu_w, aid, self.models, ini, cfg_w, self.imu_model)
            run.run()
            tot = 0.0
            for r in run.kf.records:
                sign, logdet = np.linalg.slogdet(2.0 * np.pi * np.atleast_2d(r.S))
                tot += -0.5 * (float(r.nis) + (logdet if sign > 0 else np.inf))
            out[i] = tot
        return out
