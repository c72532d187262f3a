"""Settings of the Rerun output, validated once (:class:`VizSettings`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
import ipaddress
import math
from typing import Optional, Tuple

#: Rerun output modes (parameter ``rerun_mode``).
MODES = ('off', 'save', 'spawn', 'connect', 'serve')

#: Default address of a running viewer for mode 'connect'.
DEFAULT_ADDRESS = 'rerun+http://127.0.0.1:9876/proxy'

#: Amplitude conventions of the displays: whirl-circle diameter (monitoring screens) or
#: radius (the DSP's native 0-pk).
AMPLITUDES = ('pk-pk', '0-pk')

#: Default ports of mode 'serve' (those of the rerun executable).
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an IP address or 'localhost') is a loopback address."""
    if host.strip().lower() == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host.strip()).is_loopback
    except ValueError:
        return False


def is_bind_address(host: object) -> bool:
    """Whether ``host`` is an address a server can listen on (an IP address or localhost)."""
    if not isinstance(host, str):
        return False
    if host.strip().lower() == 'localhost':
        return True
    try:
        ipaddress.ip_address(host.strip())
    except ValueError:
        return False
    return True


def _is_int(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and \
        math.isfinite(value) and int(value) == value


@dataclass(frozen=True)
class VizSettings:
    """
    Everything the Rerun output is configured with; invalid values raise at construction.

    Parameters
    ----------
    mode : str
        One of :data:`MODES`: 'save' (write ``path``), 'spawn' (start a viewer), 'connect'
        (viewer at ``address``), 'serve' (host the web viewer and a gRPC server) or 'off'.
    path : str
        Recording file for mode 'save'; its directory is created.
    address : str
        Viewer address for mode 'connect'.
    machine : str
        Machine name (recording id prefix).
    clearance_m : float
        Radial clearance r0 [m] drawn as the clearance circle (NaN: none).
    probe_angles_rad : tuple of float
        Mounting angles of the X and Y probes [rad].
    max_file_mb : float
        Size cap of one recording file [MiB]; 0: no cap.  Then ``name.0001.rrd``, ...
    max_files : int
        Recording files kept when rotating; older ones are deleted.
    spectrum_max_hz : float
        Frequency span ±f of the spectrum and cascade displays [Hz].
    cascade_rows : int
        Spectra kept in the cascade image.
    cascade_every : int
        Log the cascade image with every n-th logged view (1: with every view).
    trace_stride : int
        Sets the display density of the probe traces: about one point per
        ``trace_stride`` samples is sent, as min/max pairs that keep every peak.
    view_rate_hz : float
        Highest wall-clock rate of the per-window views and, live, of sending queued
        series; 0: every window.
    recording_id : str or None
        Recording id (files of one run share it and merge in the viewer).
    web_port, grpc_port : int or None
        Ports of mode 'serve' (None: 9090 and 9876).
    bind : str
        Address the servers of mode 'serve' listen on; 127.0.0.1 (loopback) by default.
        Anything else exposes the live data, without access control, to the network.
    trace_seconds, kinematics_seconds : float
        Visible history of the probe traces and of V_rel [s].
    amplitude : str
        'pk-pk' or '0-pk': the convention of the spectrum, 1X, Bode, polar and cascade.
    alert_ratio, danger_ratio : float
        Setpoints of the orbit-size/clearance trend (Alert < Danger).
    window_function : str
        The detector's window (its response corrects the spectrum's peak labels).

    Raises
    ------
    ValueError
        Naming the first bad setting by its detector parameter name (``rerun_...``).

    """

    mode: str = 'off'
    path: str = 'recordings/rotor_monitor.rrd'
    address: str = DEFAULT_ADDRESS
    machine: str = 'rotor'
    clearance_m: float = math.nan
    probe_angles_rad: Tuple[float, float] = (math.pi / 4.0, 3.0 * math.pi / 4.0)
    max_file_mb: float = 0.0
    max_files: int = 1
    spectrum_max_hz: float = 500.0
    cascade_rows: int = 120
    cascade_every: int = 1
    trace_stride: int = 1
    view_rate_hz: float = 1.0
    recording_id: Optional[str] = None
    web_port: Optional[int] = None
    grpc_port: Optional[int] = None
    bind: str = '127.0.0.1'
    trace_seconds: float = 0.25
    kinematics_seconds: float = 1.0
    amplitude: str = 'pk-pk'
    alert_ratio: float = 0.8
    danger_ratio: float = 3.0
    window_function: str = 'hann'

    def __post_init__(self) -> None:
        """Check every setting once."""
        object.__setattr__(self, 'probe_angles_rad',
                           tuple(float(a) for a in self.probe_angles_rad))
        if self.mode not in MODES:
            raise ValueError(f'rerun_mode must be one of {", ".join(MODES)}; got {self.mode!r}')
        if self.mode == 'save' and not str(self.path).strip():
            raise ValueError("rerun_path must name a file when rerun_mode is 'save'")
        if self.mode == 'connect' and not str(self.address).strip():
            raise ValueError("rerun_address must be set when rerun_mode is 'connect'")
        fin = math.isfinite
        checks = (
            ('max_file_mb', fin(self.max_file_mb) and self.max_file_mb >= 0,
             'a finite number >= 0 (0: no cap)'),
            ('max_files', _is_int(self.max_files) and self.max_files >= 1, 'an integer >= 1'),
            ('spectrum_max_hz', fin(self.spectrum_max_hz) and self.spectrum_max_hz > 0,
             'a finite number > 0'),
            ('cascade_rows', _is_int(self.cascade_rows) and 2 <= self.cascade_rows <= 4096,
             'an integer in [2, 4096]'),
            ('cascade_every', _is_int(self.cascade_every) and self.cascade_every >= 1,
             'an integer >= 1'),
            ('trace_stride', _is_int(self.trace_stride) and self.trace_stride >= 1,
             'an integer >= 1'),
            ('view_rate_hz', fin(self.view_rate_hz) and self.view_rate_hz >= 0,
             'a finite number >= 0 (0: every window)'),
            ('trace_seconds', fin(self.trace_seconds) and self.trace_seconds > 0,
             'a finite number > 0'),
            ('kinematics_seconds', fin(self.kinematics_seconds) and self.kinematics_seconds > 0,
             'a finite number > 0'),
            ('amplitude', self.amplitude in AMPLITUDES, f'one of {", ".join(AMPLITUDES)}'),
            ('alert_ratio', fin(self.alert_ratio) and self.alert_ratio > 0,
             'a finite number > 0'),
            ('danger_ratio', fin(self.danger_ratio) and self.danger_ratio > self.alert_ratio,
             'a finite number above rerun_alert_ratio'),
            ('web_port', self.web_port is None or (_is_int(self.web_port)
                                                   and 0 < self.web_port < 65536),
             'a TCP port in [1, 65535] or unset'),
            ('grpc_port', self.grpc_port is None or (_is_int(self.grpc_port)
                                                     and 0 < self.grpc_port < 65536),
             'a TCP port in [1, 65535] or unset'),
            ('bind', is_bind_address(self.bind),
             'an IP address (e.g. 127.0.0.1, 0.0.0.0, ::) or localhost'),
        )
        for name, ok, what in checks:
            if not ok:
                raise ValueError(f'rerun_{name} must be {what}; got {getattr(self, name)!r}')
        if len(self.probe_angles_rad) != 2:
            raise ValueError('probe_angles_rad must hold two angles (X and Y probes)')

    @property
    def view_period_s(self) -> float:
        """Shortest wall-clock interval between two logged views [s] (0: every window)."""
        return 1.0 / self.view_rate_hz if self.view_rate_hz > 0 else 0.0

    @property
    def max_file_bytes(self) -> int:
        """File size cap in bytes (0: none)."""
        return int(self.max_file_mb * 1024 * 1024)

    @property
    def amplitude_factor(self) -> float:
        """Multiplier from the DSP's 0-pk whirl-circle radius to the displayed amplitude."""
        return 2.0 if self.amplitude == 'pk-pk' else 1.0

    @property
    def exposed(self) -> bool:
        """Whether mode 'serve' listens beyond loopback."""
        return self.mode == 'serve' and not is_loopback(self.bind)

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        """Names of the settings (the keyword arguments of :class:`RerunLogger`)."""
        return tuple(f.name for f in fields(cls))


def validate_settings(mode: str, **kwargs: object) -> None:
    """Check logger settings; raise ValueError naming the first bad one (``rerun_...``)."""
    VizSettings(mode=mode, **kwargs)
