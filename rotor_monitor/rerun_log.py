"""
Rerun logging of the detector: a monitoring blueprint and columnar logging (ROS-free).

The :class:`RerunLogger` turns the detector's per-block samples and per-window results into
a Rerun recording laid out like a machinery-monitoring screen:

========================  ====================================================================
entity                    content
========================  ====================================================================
``traces/probes``         raw probe readings [µm], X and Y as two scalars per row, columnar
                          (``send_columns``), every ``trace_stride``-th sample
``traces/keyphasor``      once-per-revolution marks (points on the X trace)
``orbit/*``               unfiltered orbit, 1X ellipse, keyphasor dot, clearance circle, probe
                          axes, in the stator frame ``rotor_probe_plane`` [µm]; Rerun's 2D
                          views point +y down, so y is logged negated to show the frame y up
``spectrum/*``            full spectrum, 0-pk amplitude [µm] of each whirl circle against the
                          signed frequency [Hz] (negative: backward whirl)
``cascade``               full-spectrum cascade: the last spectra as an image, rows = windows
                          (newest at the bottom), columns = frequency, colour = dB re max
``kinematics/*``          slip speed V_rel [m/s] rebuilt from the probes, sticking samples
``regime/*``              τ_rel estimate, contact fraction, confidence; the regime as a state
                          timeline (rerun ≥ 0.24) or a text log
``whirl/*``               whirl frequency and 1X [Hz], backward/forward ratio
``speed/*``               rotor speed and the analytic critical speed Ω_c [rpm]
``events``                regime changes and input faults (text log)
========================  ====================================================================

Everything is logged on the timeline ``stamp`` that follows the message stamps (not wall
time): a timestamp timeline when the stamps look like epoch time (≥ 1e9 s), a duration
timeline otherwise (simulated time starting near 0).

The module supports rerun-sdk 0.23 up to 0.41; where the SDK changed (``Scalars`` vs
``Scalar``, ``SeriesLines`` vs ``SeriesLine``, ``serve_web`` vs ``serve_grpc`` +
``serve_web_viewer``, bar-chart abscissa, ``StateChange``) it picks what is available.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

#: Rerun output modes accepted by :class:`RerunLogger` (parameter ``rerun_mode``).
MODES = ('off', 'save', 'spawn', 'connect', 'serve')

#: Name of the timeline that follows the message stamps.
TIMELINE = 'stamp'

#: Rerun application id of the recordings (the viewer keys blueprints by it).
APPLICATION_ID = 'rotor_monitor'

#: Default address of a running viewer for mode 'connect'.
DEFAULT_ADDRESS = 'rerun+http://127.0.0.1:9876/proxy'

#: Stamps at or above this many seconds are taken for epoch time (2001-09-09).
EPOCH_THRESHOLD_S = 1.0e9

#: Queued scalar samples that force a flush of the columns: bounds the memory of the queue
#: and of the SDK's conversion when the detector runs much faster than real time.
MAX_BUFFERED = 50_000

#: Wall-clock period [s] of sending the queued series, and of the SDK's batcher tick, in
#: mode 'save'. Nobody watches a file live, and the SDK keeps metadata of every chunk in
#: memory until the file is closed (for its footer): fewer, larger chunks keep that small.
SAVE_FLUSH_S = 2.0

_UM = 1.0e6  # metres to micrometres, the unit of probe displays

# Anchor colours of the viridis map (matplotlib's, sampled at 0, .25, .5, .75, 1); a
# piecewise-linear LUT is close enough for a display and keeps matplotlib out of the node.
_VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98],
                     [253, 231, 37]], dtype=float)

_LEVEL_COLOURS = {'OK': (80, 200, 120), 'WARN': (255, 190, 40), 'ERROR': (255, 70, 70),
                  'STALE': (150, 150, 150)}


def version_tuple(text: str) -> tuple:
    """Turn a version string such as '0.23.1' or '2.1.0rc1' into a tuple of three ints."""
    parts = []
    for p in (text.split('.') + ['0', '0'])[:3]:
        digits = ''
        for ch in p:
            if not ch.isdigit():
                break
            digits += ch
        parts.append(int(digits) if digits else 0)
    return tuple(parts)


# rerun-sdk 0.23 converts time ranges with np.asarray(copy=...), which numpy < 2 refuses
# (the batch comes out corrupt); with numpy 1.x the views show their whole history.
_NUMPY_COPY_OK = version_tuple(np.__version__) >= (2, 0, 0)


def _rr() -> Any:
    import rerun as rr  # imported lazily: 'off' mode must not pay for the SDK
    return rr


def _cleanup_orphaned_streams() -> None:
    # rerun-sdk 0.41 frees a dropped stream (its batcher threads, its file sink's chunk
    # metadata) only in a sweep of orphaned recordings, which rr.init() does and a bare
    # RecordingStream never gets: without one, every rotated file leaked them.
    cleanup = getattr(getattr(_rr(), 'bindings', None),
                      'flush_and_cleanup_orphaned_recordings', None)
    if cleanup is not None:
        cleanup()


def sdk_version() -> tuple:
    """Return the installed rerun-sdk version as a tuple of ints, e.g. (0, 41, 0)."""
    return version_tuple(_rr().__version__)


def viridis(u: np.ndarray) -> np.ndarray:
    """
    Map values in [0, 1] to RGB uint8 colours of (approximately) the viridis map.

    Parameters
    ----------
    u : numpy.ndarray
        Values, clipped to [0, 1]; NaN maps to 0.

    Returns
    -------
    numpy.ndarray
        Array of shape ``u.shape + (3,)``, dtype uint8.

    """
    u = np.nan_to_num(np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
    pos = u * (len(_VIRIDIS) - 1)
    i = np.minimum(pos.astype(int), len(_VIRIDIS) - 2)
    f = (pos - i)[..., None]
    rgb = _VIRIDIS[i] * (1.0 - f) + _VIRIDIS[i + 1] * f
    return rgb.astype(np.uint8)


def ellipse_points(fwd: complex, bwd: complex, n: int = 129) -> np.ndarray:
    """
    Points of the 1X orbit z(θ) = A₊ e^{iθ} + A₋ e^{−iθ} over one revolution.

    Parameters
    ----------
    fwd, bwd : complex
        Complex amplitudes A₊ (forward circle) and A₋ (backward circle) [any length unit].
    n : int
        Number of points (the first and last coincide, closing the curve).

    Returns
    -------
    numpy.ndarray
        Array (n, 2) of (x, y).

    """
    th = np.linspace(0.0, 2.0 * math.pi, n)
    z = complex(fwd) * np.exp(1j * th) + complex(bwd) * np.exp(-1j * th)
    return np.column_stack([z.real, z.imag])


@dataclass
class WindowView:
    """
    What the logger draws for one analysis window (SI units, frame ``rotor_probe_plane``).

    Parameters
    ----------
    stamp : float
        Time of the window on the ``stamp`` timeline [s] (its last sample).
    orbit_x, orbit_y : numpy.ndarray
        Unfiltered shaft position in the frame [m] (decimated by the caller if wanted).
    freqs_hz, amp_m : numpy.ndarray
        Full spectrum: signed frequencies [Hz] (ascending) and 0-pk whirl amplitudes [m].
    regime : str
        Regime name (a :class:`rotor_monitor.core.regimes.Regime` value).
    level : str
        Diagnostic level name: 'OK', 'WARN', 'ERROR' or 'STALE'.
    fwd_1x, bwd_1x : complex or None
        1X forward and backward circle amplitudes (complex, phase at the keyphasor) [m].
    t_kin, vrel_m_s, sticking : numpy.ndarray or None
        Kinematics of the samples new in this window: times [s], slip speed V_rel [m/s]
        and whether each sample sticks (pure rolling).
    confidence, tau_rel, contact_fraction : float
        Regime confidence in [0, 1], τ_rel estimate, fraction of samples in contact.
    whirl_hz, one_x_hz, bf_ratio : float
        Dominant whirl frequency (signed) [Hz], 1X [Hz], backward/forward amplitude ratio.
    speed_rpm, critical_rpm : float
        Measured rotor speed and the analytic critical speed Ω_c (NaN if none) [rpm].

    """

    stamp: float
    orbit_x: np.ndarray
    orbit_y: np.ndarray
    freqs_hz: np.ndarray
    amp_m: np.ndarray
    regime: str = 'undetermined'
    level: str = 'OK'
    fwd_1x: Optional[complex] = None
    bwd_1x: Optional[complex] = None
    t_kin: Optional[np.ndarray] = None
    vrel_m_s: Optional[np.ndarray] = None
    sticking: Optional[np.ndarray] = None
    confidence: float = math.nan
    tau_rel: float = math.nan
    contact_fraction: float = math.nan
    whirl_hz: float = math.nan
    one_x_hz: float = math.nan
    bf_ratio: float = math.nan
    speed_rpm: float = math.nan
    critical_rpm: float = math.nan


def validate_settings(mode: str, path: str = '', address: str = '',
                      max_file_mb: float = 0.0, max_files: int = 1,
                      spectrum_max_hz: float = 500.0, cascade_rows: int = 120,
                      cascade_every: int = 1, trace_stride: int = 1,
                      view_rate_hz: float = 5.0) -> None:
    """
    Check logger settings; raise ValueError naming the first bad one.

    Parameters
    ----------
    mode, path, address : str
        Output mode, file and viewer address, as for :class:`RerunLogger`.
    max_file_mb, spectrum_max_hz : float
        File size cap and spectrum span, as for :class:`RerunLogger`.
    max_files, cascade_rows, cascade_every, trace_stride : int
        As for :class:`RerunLogger`.
    view_rate_hz : float
        As for :class:`RerunLogger`.

    """
    if mode not in MODES:
        raise ValueError(f'rerun_mode must be one of {", ".join(MODES)}; got {mode!r}')
    if mode == 'save' and not str(path).strip():
        raise ValueError("rerun_path must name a file when rerun_mode is 'save'")
    if mode == 'connect' and not str(address).strip():
        raise ValueError("rerun_address must be set when rerun_mode is 'connect'")
    checks = (
        ('rerun_max_file_mb', max_file_mb, math.isfinite(max_file_mb) and max_file_mb >= 0,
         'a finite number >= 0 (0: no cap)'),
        ('rerun_max_files', max_files, int(max_files) == max_files and max_files >= 1,
         'an integer >= 1'),
        ('rerun_spectrum_max_hz', spectrum_max_hz,
         math.isfinite(spectrum_max_hz) and spectrum_max_hz > 0, 'a finite number > 0'),
        ('rerun_cascade_rows', cascade_rows, int(cascade_rows) == cascade_rows
         and 2 <= cascade_rows <= 4096, 'an integer in [2, 4096]'),
        ('rerun_cascade_every', cascade_every, int(cascade_every) == cascade_every
         and cascade_every >= 1, 'an integer >= 1'),
        ('rerun_trace_stride', trace_stride, int(trace_stride) == trace_stride
         and trace_stride >= 1, 'an integer >= 1'),
        ('rerun_view_rate_hz', view_rate_hz, math.isfinite(view_rate_hz)
         and view_rate_hz >= 0, 'a finite number >= 0 (0: every window)'),
    )
    for name, value, ok, what in checks:
        if not ok:
            raise ValueError(f'{name} must be {what}; got {value!r}')


def rotated_path(path: str, index: int) -> str:
    """Return the name of the ``index``-th file of a rotated recording (0: ``path``)."""
    if index == 0:
        return str(path)
    p = Path(path)
    return str(p.with_name(f'{p.stem}.{index:04d}{p.suffix or ".rrd"}'))


class RerunLogger:
    """
    Logs the detector's data to Rerun, or does nothing in mode 'off'.

    Parameters
    ----------
    mode : str
        'save' (write ``path``), 'spawn' (start a viewer), 'connect' (viewer at
        ``address``), 'serve' (host the web viewer and a gRPC server) or 'off'.
    path : str
        Recording file for mode 'save'; its directory is created.
    address : str
        Viewer address for mode 'connect' (e.g. ``rerun+http://127.0.0.1:9876/proxy``).
    machine : str
        Machine name, used as the application's recording name.
    clearance_m : float
        Radial clearance r0 [m] drawn as the clearance circle (NaN: none).
    probe_angles_rad : tuple of float
        Mounting angles of the X and Y probes [rad], drawn as axes in the orbit view.
    max_file_mb : float
        Size cap of one recording file in mode 'save' [MiB]; 0 means no cap.  When a
        file reaches it, logging continues in the next file (``name.0001.rrd``, ...).
    max_files : int
        How many recording files to keep when rotating; older ones are deleted.
    spectrum_max_hz : float
        Frequency span ±spectrum_max_hz of the spectrum and cascade displays [Hz].
    cascade_rows : int
        Number of spectra kept in the cascade image.
    cascade_every : int
        Log the cascade image with every n-th logged view (it is the largest item).
    trace_stride : int
        Log every n-th probe sample and every 2n-th V_rel sample (1: every probe sample).
        The analysis always uses every sample; 4 (2.5 kHz at 10 kHz) draws lines up to
        ~250 Hz smoothly.
    view_rate_hz : float
        Highest rate (wall clock) at which the per-window views (orbit, 1X ellipse,
        spectrum, cascade) are logged, and at which queued series are sent; 0 logs every
        window.  At real time, windows of 4096 samples with 50 % overlap at 10 kHz come at
        4.9 Hz, so every one is logged; a detector running many times faster than real
        time logs a view every few windows (all scalar series keep every window).
    recording_id : str or None
        Recording id (files of one run share it and merge in the viewer).
    web_port, grpc_port : int or None
        Web viewer (HTTP) and gRPC ports of mode 'serve' (None: the SDK defaults).
    trace_seconds, kinematics_seconds : float
        Visible history of the probe traces and of V_rel (scrolling strip charts) [s].

    Raises
    ------
    ValueError
        If a setting is invalid (see :func:`validate_settings`).

    """

    def __init__(self, mode: str = 'off', path: str = 'recordings/rotor_monitor.rrd',
                 address: str = DEFAULT_ADDRESS, machine: str = 'rotor',
                 clearance_m: float = math.nan,
                 probe_angles_rad: Sequence[float] = (math.pi / 4.0, 3.0 * math.pi / 4.0),
                 max_file_mb: float = 0.0, max_files: int = 1,
                 spectrum_max_hz: float = 500.0, cascade_rows: int = 120,
                 cascade_every: int = 1, trace_stride: int = 1,
                 recording_id: Optional[str] = None, web_port: Optional[int] = None,
                 grpc_port: Optional[int] = None, trace_seconds: float = 0.25,
                 kinematics_seconds: float = 1.0, view_rate_hz: float = 5.0) -> None:
        """Validate the settings and open the sink (nothing in mode 'off')."""
        for name, value in (('trace_seconds', trace_seconds),
                            ('kinematics_seconds', kinematics_seconds)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0; got {value!r}')
        validate_settings(mode, path, address, max_file_mb, max_files, spectrum_max_hz,
                          cascade_rows, cascade_every, trace_stride, view_rate_hz)
        self.mode = mode
        self.path = str(path)
        self.address = address
        self.machine = machine
        self.clearance_m = float(clearance_m)
        self.probe_angles_rad = tuple(float(a) for a in probe_angles_rad)
        self.max_file_bytes = int(max_file_mb * 1024 * 1024)
        self.max_files = int(max_files)
        self.spectrum_max_hz = float(spectrum_max_hz)
        self.cascade_rows = int(cascade_rows)
        self.cascade_every = int(cascade_every)
        self.trace_stride = int(trace_stride)
        self.trace_seconds = float(trace_seconds)
        self.view_rate_hz = float(view_rate_hz)
        self.view_period_s = 1.0 / self.view_rate_hz if self.view_rate_hz > 0 else 0.0
        self._flush_period_s = (max(self.view_period_s, SAVE_FLUSH_S) if mode == 'save'
                                else self.view_period_s)
        self.kinematics_seconds = float(kinematics_seconds)
        self.web_port = web_port
        self.grpc_port = grpc_port
        self.recording_id = recording_id or f'{machine}-{os.getpid()}-{id(self):x}'
        self.files: List[str] = []  #: recording files written so far (mode 'save')
        self.url: Optional[str] = None  #: gRPC URL in mode 'serve'
        self._rec = None
        self._bp_stream = None  # blueprint stream of mode 'save', one for all files
        self._epoch: Optional[bool] = None
        self._cascade: Optional[np.ndarray] = None
        self._cascade_freqs: np.ndarray = np.zeros(0)
        self._cascade_next = 0
        self._windows = 0
        self._last_regime: Optional[str] = None
        self._axes_lim: Optional[float] = None
        self._bar_freqs: Optional[np.ndarray] = None
        self._views = 0
        self._last_view = -math.inf
        self._last_flush = time.monotonic()
        self._last_size_check = -math.inf
        self._blocks_since_check = 0
        self._buffers: Dict[str, List[Tuple[np.ndarray, np.ndarray]]] = {}
        self._points: Dict[str, List[Tuple[float, float]]] = {}  # one value per window
        self._buffered = 0
        if mode != 'off':
            self._open(0)

    # -- set-up ------------------------------------------------------------------------
    @property
    def enabled(self) -> bool:
        """Whether anything is logged (mode not 'off' and not closed)."""
        return self._rec is not None

    def _open(self, file_index: int) -> None:
        rr = _rr()
        batching = {}
        if self.mode == 'save' and hasattr(rr, 'ChunkBatcherConfig'):
            batching = {'batcher_config': rr.ChunkBatcherConfig(flush_tick=SAVE_FLUSH_S)}
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id, **batching)
        bp = self.blueprint()
        if self.mode == 'save':
            target = rotated_path(self.path, file_index)
            Path(target).parent.mkdir(parents=True, exist_ok=True)
            if not self._save_with_reused_blueprint(rec, target, bp):
                rec.save(target, default_blueprint=bp)
            self.files.append(target)
            self._file_index = file_index
        elif self.mode == 'spawn':
            rec.spawn(default_blueprint=bp)
        elif self.mode == 'connect':
            rec.connect_grpc(self.address, default_blueprint=bp)
        elif self.mode == 'serve':
            web = {} if self.web_port is None else {'web_port': self.web_port}
            grpc = {} if self.grpc_port is None else {'grpc_port': self.grpc_port}
            if hasattr(rec, 'serve_web'):  # rerun-sdk <= 0.23
                rec.serve_web(open_browser=False, default_blueprint=bp, **web, **grpc)
            else:
                self.url = rec.serve_grpc(default_blueprint=bp, **grpc)
                rr.serve_web_viewer(open_browser=False, connect_to=self.url, **web)
        self._rec = rec
        self._log_static()

    def _save_with_reused_blueprint(self, rec: Any, target: str, bp: Any) -> bool:
        """
        Start a file with the blueprint sent through one blueprint stream kept for all files.

        ``RecordingStream.save(default_blueprint=...)`` makes a new in-memory blueprint
        stream per call that rerun-sdk (0.23 to 0.41 at least) never frees: two threads
        and about 1 MB per rotated file. This does what it does with one stream, refilled
        for each file, through the SDK's internals; False (nothing done) where they differ.
        """
        rr = _rr()
        bindings = getattr(rr, 'bindings', None)
        try:
            if self._bp_stream is None:
                self._bp_stream = rr.RecordingStream._from_native(bindings.new_blueprint(
                    application_id=APPLICATION_ID, make_default=False,
                    make_thread_default=False, default_enabled=True))
            stream = self._bp_stream
            stream.set_time('blueprint', sequence=0)
            bp.to_blueprint()._log_to_stream(stream)
            storage = stream.memory_recording().storage
            bindings.save(path=str(target), default_blueprint=storage,
                          recording=rec.to_native())
        except (AttributeError, TypeError):
            return False
        return True

    def blueprint(self) -> Any:
        """
        Build the monitoring-screen blueprint.

        Returns
        -------
        rerun.blueprint.Blueprint
            Top row: probe traces, orbit, full spectrum; middle: cascade, V_rel with the
            stick samples, the regime timeline with τ_rel; bottom: speed against the
            critical speed, whirl frequency and backward/forward ratio, events.

        """
        rrb = _rr().blueprint

        def last(seconds: float) -> Optional[list]:
            # Dense series show only the recent past: a monitor's scrolling strip chart.
            if not _NUMPY_COPY_OK:
                return None
            return [rrb.VisibleTimeRange(
                TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
                end=rrb.TimeRangeBoundary.cursor_relative())]

        # Auto-fitted bounds: in rolling the stator yields and the orbit is several
        # clearances wide, so a fixed frame around the clearance would cut it off.
        orbit = rrb.Spatial2DView(origin='/orbit', name='Orbit [µm] (frame, y up)')
        if hasattr(rrb, 'StateTimelineView'):
            regime_state = rrb.StateTimelineView(origin='/regime/state', name='Regime')
        else:
            regime_state = rrb.TextLogView(origin='/regime/state', name='Regime')
        return rrb.Blueprint(
            rrb.Vertical(
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin='/traces', name='Probes X / Y [µm]',
                                       time_ranges=last(self.trace_seconds)),
                    orbit,
                    rrb.BarChartView(origin='/spectrum',
                                     name='Full spectrum, 0-pk [µm] (− backward, + forward)'),
                    column_shares=[2, 1.3, 2]),
                rrb.Horizontal(
                    rrb.Spatial2DView(origin='/cascade',
                                      name='Full-spectrum cascade (rows: windows, newest '
                                           'at bottom; x: frequency)'),
                    rrb.TimeSeriesView(origin='/kinematics',
                                       name='Slip speed V_rel [m/s], sticking samples',
                                       time_ranges=last(self.kinematics_seconds)),
                    rrb.Vertical(
                        regime_state,
                        rrb.TimeSeriesView(origin='/regime/stats',
                                           name='τ_rel, contact fraction, confidence'),
                        row_shares=[1, 2]),
                    column_shares=[2, 2, 2]),
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin='/speed',
                                       name='Rotor speed vs critical speed Ω_c [rpm]'),
                    rrb.TimeSeriesView(origin='/whirl/freq', name='Whirl frequency, 1X [Hz]'),
                    rrb.TimeSeriesView(origin='/whirl/ratio', name='Backward / forward ratio'),
                    rrb.TextLogView(origin='/events', name='Events'),
                    column_shares=[1.5, 1.5, 1.2, 1.8]),
                row_shares=[3, 3, 2]),
            *self._panels())

    def _panels(self) -> list:
        rrb = _rr().blueprint
        try:  # rerun-sdk >= 0.24: follow the newest data, as a live monitor should
            time_panel = rrb.TimePanel(state='collapsed', timeline=TIMELINE,
                                       play_state='following')
        except TypeError:
            time_panel = rrb.TimePanel(state='collapsed')
        return [rrb.BlueprintPanel(state='collapsed'), rrb.SelectionPanel(state='collapsed'),
                time_panel]

    def _series_style(self, path: str, colour: Sequence[int], name: str,
                      points: bool = False) -> None:
        rr = _rr()
        if points:
            style = rr.SeriesPoints(colors=[colour], names=[name], marker_sizes=[1.5])
        elif hasattr(rr, 'SeriesLines'):
            style = rr.SeriesLines(colors=[colour], names=[name], widths=[1.5])
        else:  # rerun-sdk < 0.23
            style = rr.SeriesLine(color=colour, name=name, width=1.5)
        self._rec.log(path, style, static=True)

    def _log_static(self) -> None:
        rr = _rr()
        rec = self._rec
        styles = (
            ('traces/keyphasor', (230, 230, 230), 'keyphasor', True),
            ('kinematics/vrel', (120, 200, 255), 'V_rel', False),
            ('kinematics/sticking', (255, 70, 70), 'sticking', True),
            ('regime/stats/tau_rel', (255, 70, 70), 'τ_rel', False),
            ('regime/stats/contact_fraction', (255, 190, 40), 'contact fraction', False),
            ('regime/stats/confidence', (150, 150, 150), 'confidence', False),
            ('speed/rotor', (70, 150, 255), 'rotor speed', False),
            ('speed/critical', (255, 70, 70), 'Ω_c (rolling possible above)', False),
            ('whirl/freq/whirl', (255, 70, 70), 'dominant whirl', False),
            ('whirl/freq/one_x', (70, 150, 255), '1X', False),
            ('whirl/ratio/backward_forward', (255, 140, 60), 'backward/1X forward', False),
        )
        for path, colour, name, points in styles:
            self._series_style(path, colour, name, points)
        # Both probes in one entity, two scalars per row: one time column for both, which
        # makes the traces (the bulk of the data) about 2.5 times cheaper to log.
        rec.log('traces/probes', rr.SeriesLines(
            colors=[(70, 150, 255), (255, 140, 60)], names=['X probe', 'Y probe'],
            widths=[1.5, 1.5]), static=True)
        if math.isfinite(self.clearance_m) and self.clearance_m > 0:
            th = np.linspace(0.0, 2.0 * math.pi, 181)
            r = self.clearance_m * _UM
            rec.log('orbit/clearance', rr.LineStrips2D(
                [np.column_stack([r * np.cos(th), -r * np.sin(th)])], colors=[(200, 60, 60)],
                radii=[-1.5], draw_order=1.0), static=True)
            # A strip's label sits at its centre; a point on the circle carries it instead.
            rec.log('orbit/clearance_label', rr.Points2D(
                [(0.0, -r)], colors=[(200, 60, 60)], radii=[-2.0],
                labels=[f'clearance r0 = {r:.0f} µm'], draw_order=1.0), static=True)

    def _log_axes(self, lim: float) -> None:
        """Probe axes and frame axes of the orbit view, ``lim`` µm long."""
        rr = _rr()
        self._axes_lim = lim
        vec = [(lim * math.cos(a), -lim * math.sin(a)) for a in self.probe_angles_rad]
        self._rec.log('orbit/probes', rr.Arrows2D(
            vectors=vec, colors=[(70, 150, 255), (255, 140, 60)], radii=[-1.0],
            labels=[f'X probe {math.degrees(self.probe_angles_rad[0]):.0f}°',
                    f'Y probe {math.degrees(self.probe_angles_rad[1]):.0f}°'],
            draw_order=0.5))
        self._rec.log('orbit/frame', rr.LineStrips2D(
            [[(-lim, 0.0), (lim, 0.0)], [(0.0, -lim), (0.0, lim)]], colors=[(90, 90, 90)],
            radii=[-0.5], draw_order=0.1))

    # -- time --------------------------------------------------------------------------
    def _time_column(self, t_s: np.ndarray) -> Any:
        rr = _rr()
        ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
        if self._epoch is None:
            self._epoch = bool(ns.size and ns[0] >= EPOCH_THRESHOLD_S * 1e9)
        if self._epoch:
            return rr.TimeColumn(TIMELINE, timestamp=ns.astype('datetime64[ns]'))
        return rr.TimeColumn(TIMELINE, duration=ns.astype('timedelta64[ns]'))

    def _set_time(self, t_s: float) -> None:
        ns = int(round(float(t_s) * 1e9))
        if self._epoch is None:
            self._epoch = ns >= EPOCH_THRESHOLD_S * 1e9
        rec = self._rec
        if hasattr(rec, 'set_time'):
            if self._epoch:
                rec.set_time(TIMELINE, timestamp=np.datetime64(ns, 'ns'))
            else:
                rec.set_time(TIMELINE, duration=np.timedelta64(ns, 'ns'))
        else:  # rerun-sdk < 0.23
            rec.set_time_seconds(TIMELINE, ns * 1e-9)

    def _scalar_columns(self, values: np.ndarray) -> Any:
        rr = _rr()
        values = np.asarray(values, dtype=np.float64)
        if hasattr(rr, 'Scalars'):  # a 2-D array gives one series per column
            return rr.Scalars.columns(scalars=values)
        return rr.Scalar.columns(scalar=values)  # rerun-sdk < 0.23 (1-D only)

    def _scalar(self, value: float) -> Any:
        rr = _rr()
        return rr.Scalars(float(value)) if hasattr(rr, 'Scalars') else rr.Scalar(float(value))

    def _send(self, path: str, t_s: np.ndarray, values: np.ndarray) -> None:
        if len(t_s):
            self._rec.send_columns(path, indexes=[self._time_column(t_s)],
                                   columns=self._scalar_columns(values))

    def _append(self, path: str, t_s: np.ndarray, values: np.ndarray) -> None:
        """Queue samples of a scalar series; :meth:`flush_columns` sends them as columns."""
        if len(t_s):
            self._buffers.setdefault(path, []).append((t_s, values))
            self._buffered += len(t_s)

    def flush_columns(self) -> None:
        """Send every queued scalar series with one ``send_columns`` call per entity."""
        if self._rec is None:
            return
        for path, parts in self._buffers.items():
            if parts:
                t = np.concatenate([p[0] for p in parts])
                v = np.concatenate([p[1] for p in parts])
                self._send(path, t, v)
        for path, pts in self._points.items():
            if pts:
                tv = np.array(pts, dtype=float)
                self._send(path, tv[:, 0], tv[:, 1])
        self._buffers = {}
        self._points = {}
        self._buffered = 0
        self._last_flush = time.monotonic()

    def _maybe_flush(self) -> None:
        # Batching amortises the SDK's per-call cost when the detector runs faster than
        # real time; live, a flush per view period keeps the view current; a file gets
        # every SAVE_FLUSH_S (fewer chunks, see SAVE_FLUSH_S).
        if self._buffered >= MAX_BUFFERED or \
                time.monotonic() - self._last_flush >= self._flush_period_s:
            self.flush_columns()

    # -- data --------------------------------------------------------------------------
    def log_block(self, t_s: np.ndarray, probe_x_m: np.ndarray, probe_y_m: np.ndarray,
                  phase_rad: Optional[np.ndarray] = None) -> None:
        """
        Log one block of probe samples as columns (one call per series, not per sample).

        Parameters
        ----------
        t_s : numpy.ndarray
            Sample times on the stamp timeline [s].
        probe_x_m, probe_y_m : numpy.ndarray
            Probe readings [m] (logged in µm).
        phase_rad : numpy.ndarray, optional
            Keyphasor phase [rad]; its wraps are marked on the X trace.

        """
        if self._rec is None:
            return
        # Files rotate only here, before a block: each file starts with probe data.
        self._maybe_rotate()
        s = slice(None, None, self.trace_stride)
        t = np.asarray(t_s, dtype=float)
        px = np.asarray(probe_x_m, dtype=float)
        py = np.asarray(probe_y_m, dtype=float)
        self._append('traces/probes', t[s], np.column_stack([px[s], py[s]]) * _UM)
        if phase_rad is not None and len(phase_rad) > 1:
            wraps = np.flatnonzero(np.diff(np.asarray(phase_rad, dtype=float)) < -math.pi) + 1
            if wraps.size:
                self._append('traces/keyphasor', t[wraps], px[wraps] * _UM)
        self._maybe_flush()

    def log_window(self, view: WindowView) -> None:
        """
        Log the results of one analysis window (orbit, spectrum, cascade, regime, ...).

        Parameters
        ----------
        view : WindowView
            The window's results in SI units.

        """
        if self._rec is None:
            return
        self._windows += 1
        now = time.monotonic()
        if self.view_period_s <= 0.0 or now - self._last_view >= self.view_period_s:
            self._last_view = now
            self._set_time(view.stamp)
            self._log_views(view)
        else:
            self._add_cascade_row(view)  # the cascade keeps every window's spectrum
        if view.t_kin is not None and view.vrel_m_s is not None and len(view.t_kin):
            # V_rel is drawn over a second of history, so half the trace density suffices.
            s = slice(None, None, 2 * self.trace_stride)
            t = np.asarray(view.t_kin, dtype=float)[s]
            v = np.asarray(view.vrel_m_s, dtype=float)[s]
            self._append('kinematics/vrel', t, v)
            if view.sticking is not None:
                # Markers of the stick intervals: a quarter of the V_rel points suffices to
                # draw them as a band, at a quarter of the cost.
                idx = np.flatnonzero(np.asarray(view.sticking, dtype=bool)[s])[::4]
                self._append('kinematics/sticking', t[idx], v[idx])
        stamp = float(view.stamp)
        for path, value in (('regime/stats/tau_rel', view.tau_rel),
                            ('regime/stats/contact_fraction', view.contact_fraction),
                            ('regime/stats/confidence', view.confidence),
                            ('speed/rotor', view.speed_rpm),
                            ('speed/critical', view.critical_rpm),
                            ('whirl/freq/whirl', view.whirl_hz),
                            ('whirl/freq/one_x', view.one_x_hz),
                            ('whirl/ratio/backward_forward', view.bf_ratio)):
            if math.isfinite(value):
                self._points.setdefault(path, []).append((stamp, float(value)))
                self._buffered += 1
        if view.regime != self._last_regime:
            self._set_time(view.stamp)
            self._log_regime(view)
        self._maybe_flush()

    def _log_views(self, view: WindowView) -> None:
        """Orbit, 1X ellipse, spectrum and cascade image of one window (at the set time)."""
        rr = _rr()
        rec = self._rec
        ox = np.asarray(view.orbit_x, dtype=float) * _UM
        oy = np.asarray(view.orbit_y, dtype=float) * _UM
        if ox.size:
            r_max = float(np.max(np.hypot(ox, oy)))
            rec.log('orbit/unfiltered', rr.LineStrips2D(
                [np.column_stack([ox, -oy])], colors=[(120, 200, 255)],
                radii=[-0.75], draw_order=2.0))
            # Axes a little longer than the orbit (or the clearance); redrawn only when the
            # orbit size changes by more than 20 %.
            clr = self.clearance_m * _UM if math.isfinite(self.clearance_m) else 0.0
            lim = 1.2 * max(r_max, clr, 1e-6)
            if self._axes_lim is None or abs(lim / self._axes_lim - 1.0) > 0.2:
                self._log_axes(lim)
        if view.fwd_1x is not None and view.bwd_1x is not None:
            pts = ellipse_points(view.fwd_1x * _UM, view.bwd_1x * _UM)
            pts[:, 1] *= -1.0
            rec.log('orbit/ellipse_1x', rr.LineStrips2D(
                [pts], colors=[(255, 230, 80)], radii=[-1.5], draw_order=3.0))
            kp = (view.fwd_1x + view.bwd_1x) * _UM  # 1X position at the keyphasor mark
            rec.log('orbit/keyphasor', rr.Points2D(
                [(kp.real, -kp.imag)], colors=[(255, 255, 255)], radii=[-4.0],
                labels=['1X, keyphasor'], draw_order=4.0))
        self._log_spectrum(view)

    def _log_regime(self, view: WindowView) -> None:
        rr = _rr()
        self._last_regime = view.regime
        colour = _LEVEL_COLOURS.get(view.level, (200, 200, 200))
        if hasattr(rr, 'StateChange'):
            self._rec.log('regime/state', rr.StateChange(state=view.regime))
        else:
            self._rec.log('regime/state', rr.TextLog(view.regime, level=view.level,
                                                     color=colour))
        conf = f'{view.confidence:.2f}' if math.isfinite(view.confidence) else 'n/a'
        tau = f'{view.tau_rel:.3f}' if math.isfinite(view.tau_rel) else 'n/a'
        self._rec.log('events', rr.TextLog(
            f'regime {view.regime} (confidence {conf}, tau_rel {tau})', level=view.level,
            color=colour))

    def _add_cascade_row(self, view: WindowView) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """Cut the spectrum to ±spectrum_max_hz [µm] and append it to the cascade buffer."""
        f = np.asarray(view.freqs_hz, dtype=float)
        a = np.asarray(view.amp_m, dtype=float) * _UM
        if f.size == 0 or f.shape != a.shape:
            return None
        keep = np.abs(f) <= self.spectrum_max_hz
        f, a = f[keep], a[keep]
        if f.size == 0:
            return None
        cf = self._cascade_freqs
        if self._cascade is None or cf.size != f.size or cf[0] != f[0] or cf[-1] != f[-1]:
            self._cascade = np.full((self.cascade_rows, f.size), np.nan)
            self._cascade_freqs = f.copy()
            self._cascade_next = 0
            self._log_cascade_axis(f)
        # Ring buffer: row _cascade_next is the oldest; the image is rolled when drawn.
        self._cascade[self._cascade_next] = a
        self._cascade_next = (self._cascade_next + 1) % self.cascade_rows
        return f, a

    def _log_spectrum(self, view: WindowView) -> None:
        rr = _rr()
        cut = self._add_cascade_row(view)
        if cut is None:
            return
        f, a = cut
        if sdk_version() >= (0, 24, 0):  # bar charts take an abscissa from 0.24 on
            sides = (('backward', f < 0, (255, 90, 90)), ('forward', f >= 0, (80, 160, 255)))
            if self._bar_freqs is None or self._bar_freqs.shape != f.shape or not np.allclose(
                    self._bar_freqs, f):
                # The frequency axis is static; only the bar heights change per window
                # (converting the abscissa costs more than the values).
                self._bar_freqs = f.copy()
                width = float(np.median(np.diff(f))) if f.size > 1 else 1.0
                comp = rr.components
                for side, sel, colour in sides:
                    # Component batches: BarChart.from_fields without values warns.
                    self._rec.log(f'spectrum/{side}', [
                        comp.TensorDataBatch(f[sel]).described(
                            rr.BarChart.descriptor_abscissa()),
                        comp.LengthBatch([width]).described(rr.BarChart.descriptor_widths()),
                        comp.ColorBatch([colour]).described(rr.BarChart.descriptor_color()),
                    ], static=True)
            for side, sel, _ in sides:
                if sel.any():
                    self._rec.log(f'spectrum/{side}', rr.BarChart.from_fields(values=a[sel]))
        else:
            self._rec.log('spectrum/full', rr.BarChart(a, color=(80, 160, 255)))
        self._views += 1
        # Views 1, 1 + n, 1 + 2n, ...: the cascade shows from the first view on.
        if (self._views - 1) % self.cascade_every:
            return
        rows = np.roll(self._cascade, -self._cascade_next, axis=0)  # oldest row first
        with np.errstate(divide='ignore', invalid='ignore'):
            peak = np.nanmax(rows)
            db = 20.0 * np.log10(np.maximum(rows, 1e-12) / peak)
        rgb = viridis((db + 60.0) / 60.0)  # 60 dB dynamic range
        rgb[np.isnan(rows)] = 0
        # JPEG: the image is the largest item (147 KB raw for 120 x 410), ~10x smaller so.
        self._rec.log('cascade/image', rr.Image(rgb).compress(jpeg_quality=85))

    def _log_cascade_axis(self, f: np.ndarray) -> None:
        """Frequency ticks under the cascade image, in its pixel coordinates."""
        rr = _rr()
        span = max(abs(float(f[0])), abs(float(f[-1])))
        decade = 10.0 ** math.floor(math.log10(max(span / 3.0, 1e-9)))
        step = next(m * decade for m in (1.0, 2.0, 5.0, 10.0) if span / (m * decade) <= 3.5)
        ticks = np.arange(-math.floor(span / step), math.floor(span / step) + 1) * step
        col = np.interp(ticks, f, np.arange(f.size)) + 0.5
        rows = float(self.cascade_rows)
        strips = [[(c, rows), (c, rows + 3.0)] for c in col]
        zero = float(np.interp(0.0, f, np.arange(f.size))) + 0.5
        strips.append([(zero, 0.0), (zero, rows)])
        self._rec.log('cascade/axis', rr.LineStrips2D(
            strips, colors=[(200, 200, 200)], radii=[0.3], draw_order=5.0), static=True)
        self._rec.log('cascade/ticks', rr.Points2D(
            [(c, rows + 5.0) for c in col], radii=[0.01], colors=[(200, 200, 200)],
            labels=[f'{t:+.0f} Hz' if t else '0' for t in ticks], draw_order=5.0),
            static=True)

    def log_event(self, stamp: float, text: str, level: str = 'WARN') -> None:
        """
        Log a text event (input fault, stale stream, resynchronisation).

        Parameters
        ----------
        stamp : float
            Time on the stamp timeline [s].
        text : str
            What happened.
        level : str
            'OK', 'WARN', 'ERROR' or 'STALE' (shown as the text log level).

        """
        if self._rec is None:
            return
        self._set_time(stamp)
        self._rec.log('events', _rr().TextLog(
            text, level=level, color=_LEVEL_COLOURS.get(level, (200, 200, 200))))

    # -- size cap and shutdown -----------------------------------------------------------
    def _maybe_rotate(self) -> None:
        if self.mode != 'save' or self.max_file_bytes <= 0:
            return
        # The file size is checked every 8 blocks or 0.2 s: a stat() per block costs more.
        self._blocks_since_check += 1
        now = time.monotonic()
        if now - self._last_size_check < 0.2 and self._blocks_since_check < 8:
            return
        self._last_size_check, self._blocks_since_check = now, 0
        try:
            size = os.path.getsize(self.files[-1])
        except OSError:
            return
        # Queued samples will take about 16 bytes each (time and value) once sent.
        if size + 16 * self._buffered < self.max_file_bytes:
            return
        self._finish()
        self._cascade = None
        self._last_regime = None
        self._axes_lim = None
        self._bar_freqs = None
        self._open(self._file_index + 1)
        while len(self.files) > self.max_files:
            old = self.files.pop(0)
            try:
                os.remove(old)
            except OSError:
                pass

    def _finish(self) -> None:
        if self._rec is not None:
            self.flush_columns()
        rec, self._rec = self._rec, None
        if rec is None:
            return
        try:
            rec.flush()
        finally:
            rec.disconnect()  # drops the sink: a file gets its footer and is complete
            del rec
            _cleanup_orphaned_streams()

    def close(self) -> None:
        """Flush everything and close the sink (the .rrd file is complete afterwards)."""
        self._finish()
        if self._bp_stream is not None:
            self._bp_stream = None
            _cleanup_orphaned_streams()

    def __enter__(self) -> 'RerunLogger':
        """Return self (use as a context manager to close on exit)."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Close the logger."""
        self.close()
