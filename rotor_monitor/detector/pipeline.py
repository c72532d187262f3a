"""
One analysis window in, one :class:`~rotor_monitor.detector.report.WindowReport` out.

:class:`WindowPipeline` holds what the analysis of a window needs and outlives a
window: the slow-roll runout vector, the ROS-free :class:`~rotor_monitor.dsp.WindowAnalyzer`
of the sample rate in force, the μ estimator (:mod:`rotor_monitor.detector.friction`, in
its own thread) and the model check with the μ it chooses.  The stream around it (time
base, sliding windows, faults) and the status are :class:`~rotor_monitor.detector.core.
DetectorCore`'s.
"""

from __future__ import annotations

from dataclasses import replace
import math
import time
from typing import Any, Iterator, Optional, Tuple

import numpy as np

from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.detector.friction import (friction_view, FrictionSetup, FrictionTracker,
                                             mu_choice)
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.detector.report import build_report, window_view, WindowReport
from rotor_monitor.dsp import WindowAnalyzer
from rotor_monitor.dsp.regime import analytic_check
from rotor_monitor.dsp.synthetic import rubbing_orbit
from rotor_monitor.interface.probe_stream import ProbeBlock


class WindowPipeline:
    """
    The per-window analysis: runout, DSP pipeline, μ estimate and model check.

    Parameters
    ----------
    cfg : DetectorConfig
        Configuration.

    """

    def __init__(self, cfg: DetectorConfig) -> None:
        """Build the analyzer at the configured sample rate (and the μ estimator if on)."""
        self.analysis_s = 0.0      #: CPU time spent in the DSP pipeline [s]
        self.friction: Optional[FrictionTracker] = None   #: μ estimator (own thread)
        self._runout_key: Optional[tuple] = None
        self._logged_kin_until = -math.inf
        self._model_key: Optional[tuple] = None   # (machine, μ, γ) of _model_est
        self._model_est: Any = None
        self.build(cfg, cfg.sample_rate_hz)

    def build(self, cfg: DetectorConfig, rate_hz: float) -> None:
        """
        (Re)build the analysis for a configuration and a sample rate.

        Parameters
        ----------
        cfg : DetectorConfig
            Configuration.
        rate_hz : float
            Sample rate of the stream [Hz] (the configured one, or the one it changed to).

        """
        self.cfg = cfg
        self.machine = cfg.machine
        # A captured (or loaded) runout vector outlives rebuilds for a new rate or machine
        # model; only a change of its own settings starts it afresh.
        runout_key = (cfg.slow_roll_min_rpm, cfg.slow_roll_max_rpm, cfg.slow_roll_revolutions,
                      cfg.runout_harmonics, cfg.runout_file)
        if runout_key != self._runout_key:
            self.runout = cfg.runout_compensator()
            self._runout_key = runout_key
        self.analyzer = WindowAnalyzer(cfg.analyzer_config(rate_hz), runout=self.runout)
        self._build_friction(cfg)

    def _build_friction(self, cfg: DetectorConfig) -> None:
        # The tracker rebuilds its estimator only when the machine, scale or γ changed
        # (a new sample rate or window keeps the posterior: μ is the machine's).
        if not cfg.friction_estimation:
            if self.friction is not None:
                self.friction.close()
                self.friction = None
            return
        setup = FrictionSetup.of(cfg.model, cfg.scale, cfg.estimate_gamma)
        if self.friction is None:
            self.friction = FrictionTracker(setup, cfg.mu, cache_dir=cfg.friction_cache_dir)
        else:
            self.friction.configure(setup, cfg.mu)

    def analyse(self, w: Any) -> WindowReport:
        """
        Analyse one window of the stream.

        Parameters
        ----------
        w : rotor_monitor.dsp.Window
            The window (from :class:`~rotor_monitor.dsp.SlidingWindows`).

        Returns
        -------
        WindowReport
            Its record in SI, with the μ the model check used and where it came from.

        Raises
        ------
        Exception
            Whatever the analyzer raises (``ValueError``: it refuses the data).

        """
        c0 = time.process_time()
        try:
            res = self.analyzer.analyze_window(w)
        finally:
            self.analysis_s += time.process_time() - c0
        res, mu_used, source = self._model_check(res)
        report = build_report(res, self.machine, w.t)
        report.mu_used, report.mu_source = mu_used, source
        return report

    def _model_check(self, res: Any) -> Tuple[Any, float, str]:
        """Queue the window for the μ estimator; redo the model check with the chosen μ."""
        typed = self.cfg.mu
        if self.friction is None:
            return res, typed, 'typed'
        self.friction.submit_window(res)
        est = self.friction.latest.estimate
        mu, source = mu_choice(typed, est)
        chk = res.analytic
        if source == 'estimate':
            chk = analytic_check(self._estimated_model(mu, est.gamma), res.kinematics.omega_mean,
                                 res.regime.regime)
        # One copy of the (large, frozen) window result per window, with the check and its
        # note together: the estimator is on by default and this runs for every window.
        chk = replace(chk, note=f'mu {mu:.3f} ({source}): {chk.note}')
        return replace(res, analytic=chk), mu, source

    def _estimated_model(self, mu: float, gamma: float) -> Any:
        """Return the configured machine with the estimated μ (and γ when it is estimated)."""
        model = self.cfg.model
        key = (model, mu, gamma if self.cfg.estimate_gamma else model.gamma)
        # The estimate changes a few times a second at most, the window many times more
        # often: the validated RotorParams is built once per estimate.
        if self._model_key != key:
            self._model_key = key
            self._model_est = replace(model, mu=key[1], gamma=key[2])
        return self._model_est

    def view(self, report: WindowReport, level: str, why: str) -> Any:
        """
        Return the Rerun view of a window (each kinematics sample is logged once).

        Parameters
        ----------
        report : WindowReport
            The window's record.
        level : str
            Name of the status level of its regime.
        why : str
            Why the regime has that level.

        """
        cfg = self.cfg
        view = window_view(report, level, self._logged_kin_until, cfg.rerun_orbit_points,
                           why, cfg.probe_angles_rad)
        self._logged_kin_until = report.stamp_s
        if self.friction is not None:
            view.friction = friction_view(self.friction.latest, cfg.mu, cfg.scale)
        return view

    def close(self) -> None:
        """Stop the friction estimator's thread."""
        if self.friction is not None:
            self.friction.close()
            self.friction = None


def warm_up_blocks(cfg: DetectorConfig) -> Iterator[ProbeBlock]:
    """
    Yield a synthetic probe stream for :meth:`DetectorCore.warm_up`: two windows each.

    First a stick–slip rub in full contact on the rolling radius (sticking on half of
    each relative turn: the folded sticking analysis), then a forward 1X circle inside
    the clearance (no contact), read by the configured probes at the configured rate,
    with a little noise.
    """
    fs, n = cfg.sample_rate_hz, cfg.window_length
    block = max(1, min(cfg.max_block_size, n))
    omega = 0.4
    radius = max(float(rolling_radius(omega, cfg.beta, cfg.r0, cfg.rd)), 1.05 * cfg.r0)

    def stick_slip(psi: np.ndarray) -> np.ndarray:
        q = np.mod(psi, 2.0 * math.pi)
        return np.where(q < math.pi, 0.5 * q ** 2 * (math.pi - q), 0.0)

    rub = rubbing_orbit(2 * n, fs, omega, radius, stick_slip, rd=cfg.rd, scale=cfg.scale)
    t = np.arange(4 * n) / fs
    w_rotor = omega * cfg.omega2
    z = np.concatenate([rub.x_m + 1j * rub.y_m,
                        0.5 * cfg.clearance_m * np.exp(1j * w_rotor * t[2 * n:])])
    z = z + 5e-3 * cfg.clearance_m * np.random.default_rng(0).standard_normal(t.size)
    px, py = cfg.probes.to_probes(z.real, z.imag)
    phase = np.concatenate([rub.phase, np.mod(w_rotor * t[2 * n:], 2.0 * math.pi)])
    for i0 in range(0, t.size - block + 1, block):
        sl = slice(i0, i0 + block)
        t_offset = t[sl] - t[i0]
        stamp_ns = int(round(t[i0] * 1e9))
        yield ProbeBlock(stamp_ns=stamp_ns, t_offset=t_offset, t=stamp_ns * 1e-9 + t_offset,
                         x=px[sl], y=py[sl], phase=phase[sl])
