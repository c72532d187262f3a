"""
:class:`RerunLogger`: the detector's one entry point to Rerun (ROS-free).

A thin facade: the settings are validated once (:class:`VizSettings`), the blueprint is
built once (:func:`build_blueprint`), the :class:`Sink` owns streams, files and server,
and each panel logs its own entities.  Scalar series are queued and sent as columns.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any, List, Optional

import numpy as np

from rotor_monitor.viz import strips
from rotor_monitor.viz.blueprint import build_blueprint
from rotor_monitor.viz.columns import ColumnQueue, StampTimeline
from rotor_monitor.viz.panels.machinery import BodePolarPanel
from rotor_monitor.viz.panels.orbit import OrbitPanel, ShaftPositionPanel, UM
from rotor_monitor.viz.panels.spectrum import CascadePanel, SpectrumPanel
from rotor_monitor.viz.panels.status import StatusPanel
from rotor_monitor.viz.panels.trends import one_x_readings, TrendPanel
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.sink import Sink
from rotor_monitor.viz.view import WindowView

#: Queued values (after decimation) that force a flush of the columns: bounds the memory
#: of the queue and of the SDK's conversion when the detector runs much faster than real
#: time (about 5 MB); strip-chart samples are held in batches and decimated before
#: (viz.strips.COMPACT_ROWS).
MAX_BUFFERED = 200_000

#: Wall-clock period [s] of sending the queued series in mode 'save': nobody watches a
#: file live, and each flush costs one ``send_columns`` call per entity (about 150 µs of
#: CPU each at real time, some 15 entities; ~4 ms per flush with the decimation, measured),
#: nearly the same for ten seconds of data as for two.  Live modes send with every view.
SAVE_COLUMNS_FLUSH_S = 10.0


class RerunLogger:
    """
    Logs the detector's data to Rerun, or does nothing in mode 'off'.

    Parameters
    ----------
    mode : str
        'save', 'spawn', 'connect', 'serve' or 'off' (see :class:`VizSettings`).
    settings : VizSettings, optional
        All settings at once; otherwise the keyword arguments are its fields.
    **kwargs
        Fields of :class:`VizSettings` (path, address, clearance_m, bind, ...).

    Raises
    ------
    ValueError
        If a setting is invalid; the message names it.
    RuntimeError
        If mode 'serve' cannot start its server.

    """

    def __init__(self, mode: str = 'off', settings: Optional[VizSettings] = None,
                 **kwargs: Any) -> None:
        """Validate the settings and open the sink (nothing in mode 'off')."""
        self.settings = settings if settings is not None else VizSettings(mode=mode, **kwargs)
        s = self.settings
        self.recording_id = s.recording_id or f'{s.machine}-{os.getpid()}-{id(self):x}'
        self._flush_period_s = (max(s.view_period_s, SAVE_COLUMNS_FLUSH_S)
                                if s.mode == 'save' else s.view_period_s)
        self._timeline = StampTimeline()
        self._queue = ColumnQueue()
        self.orbit = OrbitPanel(s)
        self.shaft = ShaftPositionPanel(s)
        self.spectrum = SpectrumPanel(s)
        self.cascade = CascadePanel(s)
        self.machinery = BodePolarPanel(s)
        self.status = StatusPanel()
        self.trends = TrendPanel(s)
        self._panels = (self.orbit, self.shaft, self.spectrum, self.cascade, self.machinery,
                        self.status)
        self._views = 0
        self._last_view = -math.inf
        self._last_flush = time.monotonic()
        self._blueprint: Any = None
        self._cut_key: Optional[tuple] = None
        self._last_stamp: Optional[float] = None
        self._cut: tuple = (0, 0, np.zeros(0))
        self.sink = Sink(s, self.blueprint() if s.mode != 'off' else None, self.recording_id)
        if self.sink.rec is not None:
            self._log_static()

    # -- properties ------------------------------------------------------------------------
    @property
    def enabled(self) -> bool:
        """Whether anything is logged (mode not 'off' and not closed)."""
        return self.sink.rec is not None

    @property
    def mode(self) -> str:
        """Return the output mode."""
        return self.settings.mode

    @property
    def files(self) -> List[str]:
        """Return the recording files written and kept so far (mode 'save')."""
        return self.sink.files

    @property
    def path(self) -> Optional[str]:
        """Return the first file of this run (mode 'save'; see :func:`sink.fresh_path`)."""
        return self.sink.path

    @property
    def url(self) -> Optional[str]:
        """Return the gRPC URL of the server of mode 'serve'."""
        return self.sink.url

    @property
    def startup_warnings(self) -> List[str]:
        """Warnings of the start (e.g. serving beyond loopback), for the node's log."""
        return self.sink.warnings

    def viewer_problem(self) -> Optional[str]:
        """Why the viewer of mode 'connect' gets no data now (None: it listens, or no viewer)."""
        return self.sink.watch.problem() if self.sink.watch is not None else None

    def blueprint(self) -> Any:
        """Build (once) and return the monitoring-screen blueprint."""
        if self._blueprint is None:
            self._blueprint = build_blueprint(self.settings)
        return self._blueprint

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) what logging needs, when it logs at all."""
        if self.sink.rec is not None:
            strips.warm_up()

    def _log_static(self) -> None:
        rec = self.sink.rec
        self.trends.log_static(rec)
        self.status.log_static(rec)
        self.orbit.log_static(rec)
        self.shaft.log_static(rec)
        self.spectrum.log_static(rec)
        self.cascade.log_static(rec)
        self.machinery.log_static(rec)

    # -- columns ---------------------------------------------------------------------------
    def flush_columns(self) -> None:
        """Send every queued series (one ``send_columns`` call per entity)."""
        if self.sink.rec is None:
            return
        self.status.flush_pending(self.sink.rec, self._timeline)
        self.trends.send(self._queue)
        self._queue.flush(self.sink.rec, self._timeline)
        self.trends.table.flush(self.sink.rec, self._timeline)
        self._last_flush = time.monotonic()

    def _maybe_flush(self) -> None:
        # Batching amortises the SDK's per-call cost when the detector runs faster than
        # real time; live, a flush per view period keeps the view current; a file gets
        # one every SAVE_COLUMNS_FLUSH_S (fewer calls and chunks: see sink.SAVE_FLUSH_S).
        if self._queue.queued >= MAX_BUFFERED or \
                time.monotonic() - self._last_flush >= self._flush_period_s:
            self.flush_columns()

    # -- data ------------------------------------------------------------------------------
    def log_block(self, t_s: np.ndarray, probe_x_m: np.ndarray, probe_y_m: np.ndarray,
                  phase_rad: Optional[np.ndarray] = None) -> None:
        """
        Log one block of probe samples as columns.

        The arrays are held, not copied, until the block's batch is decimated (at most
        :data:`~rotor_monitor.viz.strips.COMPACT_ROWS` samples later, or the next flush):
        the caller does not modify them afterwards (the detector's decoded blocks are its
        own, new for every message).

        Parameters
        ----------
        t_s : numpy.ndarray
            Sample times on the stamp timeline [s].
        probe_x_m, probe_y_m : numpy.ndarray
            Probe readings [m] (logged in µm).
        phase_rad : numpy.ndarray, optional
            Keyphasor phase [rad]; its wraps are marked on the X trace.

        """
        if self.sink.rec is None:
            return
        # Files rotate only here, before a block: each file starts with probe data.
        if self.sink.due_for_rotation(self._queue.queued + self.trends.pending()):
            self._rotate()
        self.trends.block(self._queue, t_s, probe_x_m, probe_y_m, phase_rad)
        self._maybe_flush()

    def log_window(self, view: WindowView) -> None:
        """
        Log the results of one analysis window.

        Every window's scalars are queued; the views (orbit, spectrum, cascade, Bode,
        shaft position) are logged at most ``view_rate_hz`` times per second of wall time.

        Parameters
        ----------
        view : WindowView
            The window's results in SI units.

        """
        rec = self.sink.rec
        if rec is None:
            return
        rpm = float(view.speed_rpm)
        self._last_stamp = float(view.stamp)
        readings = one_x_readings(view, self.settings)
        self.trends.window(self._queue, view, readings)
        self.status.window(rec, self._timeline, self._queue, view, rpm)
        self.machinery.add(view, readings)
        cut = self._cut_spectrum(view)
        if cut is not None:
            self.cascade.add(cut[0], cut[1], rpm)  # the cascade keeps every window
        now = time.monotonic()
        if self.settings.view_period_s <= 0.0 or \
                now - self._last_view >= self.settings.view_period_s:
            self._last_view = now
            self._timeline.set_time(rec, view.stamp)
            self._log_views(rec, view, cut)
        self._maybe_flush()

    def _cut_spectrum(self, view: WindowView) -> Optional[tuple]:
        """Cut the spectrum to ±spectrum_max_hz, in the display convention [µm]."""
        f = np.asarray(view.freqs_hz, dtype=float)
        a = np.asarray(view.amp_m, dtype=float)
        if f.size == 0 or f.shape != a.shape:
            return None
        key = (f.size, f[0], f[-1])
        if self._cut_key != key:  # the bins are the same window after window
            lim = self.settings.spectrum_max_hz
            lo = int(np.searchsorted(f, -lim, side='left'))
            hi = int(np.searchsorted(f, lim, side='right'))
            self._cut_key, self._cut = key, (lo, hi, f[lo:hi].copy())
        lo, hi, fc = self._cut
        if hi <= lo:
            return None
        return fc, a[lo:hi] * (UM * self.settings.amplitude_factor)

    def _log_views(self, rec: Any, view: WindowView, cut: Optional[tuple]) -> None:
        self.orbit.log(rec, view)
        self.shaft.log(rec, view)
        self.machinery.log(rec)
        if cut is not None:
            self.spectrum.log(rec, view, cut[0], cut[1])
            self._views += 1
            # Views 1, 1 + n, 1 + 2n, ...: the cascade shows from the first view on.
            if (self._views - 1) % self.settings.cascade_every == 0:
                self.cascade.log(rec)

    def log_event(self, stamp: float, text: str, level: str = 'WARN') -> None:
        """
        Log a text event (level change, input fault, stale stream, resynchronisation).

        Parameters
        ----------
        stamp : float
            Time on the stamp timeline [s].
        text : str
            What happened.
        level : str
            'OK', 'WARN', 'ERROR' or 'STALE'.

        """
        if self.sink.rec is None:
            return
        self.status.event(self.sink.rec, self._timeline, self._queue, float(stamp), text,
                          level)

    def log_status(self, stamp: float, level: str, message: str,
                   speed_rpm: float = math.nan) -> None:
        """
        Log the detector's published status (level with faults and staleness).

        Once called, it is the status-level series and its level changes are the events
        (the window's own level is no longer used).

        Parameters
        ----------
        stamp : float
            Time on the stamp timeline [s].
        level : str
            'OK', 'WARN', 'ERROR' or 'STALE'.
        message : str
            The status message (the reason of the level).
        speed_rpm : float
            Rotor speed, for the rpm timeline (NaN: unknown).

        """
        if self.sink.rec is None:
            return
        self.status.status(self.sink.rec, self._timeline, self._queue, float(stamp), level,
                           message, float(speed_rpm))

    # -- size cap and shutdown -----------------------------------------------------------
    def _rotate(self) -> None:
        self._final_views()
        self.flush_columns()
        self.sink.rotate()
        for panel in self._panels:
            panel.reset()
        self._log_static()

    def close(self) -> None:
        """Flush everything and close the sink (the .rrd file is complete afterwards)."""
        if self.sink.rec is not None:
            self._final_views()
            self.flush_columns()
        self.sink.close()

    def _final_views(self) -> None:
        # The rate-limited plots (Bode, polar) end with the last window's state, at its
        # stamp: a file written faster than real time would otherwise end stale.
        if self._last_stamp is not None:
            self._timeline.set_time(self.sink.rec, self._last_stamp)
            self.machinery.log(self.sink.rec, force=True)

    def __enter__(self) -> 'RerunLogger':
        """Return self (use as a context manager to close on exit)."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Close the logger."""
        self.close()
