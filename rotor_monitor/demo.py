"""
``scripts/demo``: the sim and the detector as two processes over DDS, and a summary.

Two scenarios on the paper's base machine (β 0.04, ζ 0.05, γ 0.05, R0 1.05, Rd 21 on
f_n = 100 Hz, e = 0.2 mm):

* ``runup`` (default): μ = 0.3, a run-up from 100 to 5200 rpm at 255 rpm/s from a small
  forward orbit, through Ω_c (Eq. 19: 0.0528, 317 rpm).  Above Ω_c dry whip is possible
  but the machine first rubs forward (intermittent, then full forward rub: the detector
  flags "rolling possible, not observed"); near 3300 rpm (Ω ≈ 0.55) the forward rub
  gives way to friction-driven backward whirl, pure rolling, which the detector raises to
  ERROR as sustained dry whip.  Ω_c is necessary for dry whip, not sufficient.
* ``coastdown``: μ = 0.2 (Ω_c = 0.129, 771 rpm), from backward whirl at 2400 rpm (the
  stick–slip case of the paper's Fig. 6) down to 300 rpm at 120 rpm/s: stick–slip, pure
  rolling, the loss of rolling at Ω_c, and forward rub.

The nodes are started through ``<prefix>/lib/rotor_monitor/<exe>`` as ``ros2 run`` does,
the detector saves ``recordings/rotor_monitor.rrd``, both are stopped with SIGINT and
must exit 0, and the recording is checked with ``rerun rrd verify``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

from rotor_monitor.processes import (child_env, DEMO_DOMAIN_ID, DiagnosticsListener,
                                     NodeProcess, resolve_executable)

#: Sim parameters of the scenarios (names of config/sim.yaml).
SCENARIOS: Dict[str, Dict[str, Any]] = {
    'runup': {
        'machine_name': 'demo_rotor',
        'profile': 'ramp',
        'initial_whirl': 'forward',
        'ramp_start_rpm': 100.0,
        'ramp_end_rpm': 5200.0,
        'ramp_rate_rpm_per_s': 255.0,
        'mu': 0.3,
        'gamma': 0.05,
    },
    'coastdown': {
        'machine_name': 'demo_rotor',
        'profile': 'ramp',
        'initial_whirl': 'backward',
        'ramp_start_rpm': 2400.0,
        'ramp_end_rpm': 300.0,
        'ramp_rate_rpm_per_s': 120.0,
        'mu': 0.2,
        'gamma': 0.05,
    },
}
SCENARIO = SCENARIOS['runup']
DURATION_S = 20.0
RECORDING = Path('recordings') / 'rotor_monitor.rrd'
STALE = 'stale'
#: What the summary calls a status before the detector's first analysed window.
NO_WINDOW = 'no_window_yet'
#: diagnostic_msgs/DiagnosticStatus.STALE as an int (the message constant is bytes).
STALE_LEVEL = 3


def ros_args(params: Mapping[str, Any]) -> List[str]:
    """
    Turn parameters into ``--ros-args -p name:=value`` command-line arguments.

    Parameters
    ----------
    params : mapping
        Parameter names and values (bool, int, float or str).

    Returns
    -------
    list of str
        The arguments, empty for no parameters.

    """
    out: List[str] = []
    for name, value in params.items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, float):
            text = repr(value)
        else:
            text = str(value)
        out += ['-p', f'{name}:={text}']
    return ['--ros-args', *out] if out else []


class Report(NamedTuple):
    """
    One regime report of the detector or of the sim's ground truth.

    Attributes
    ----------
    t : float
        Receive time [s since the sim's first block].
    regime : str
        ``Regime`` value, or ``'stale'``.
    speed_rpm : float
        Rotor speed [rpm] (NaN where unknown).
    tau_rel : float
        Sticking fraction: the detector's τ_rel estimate, or the exact fraction on Σs of
        the sim's block (NaN where not given).

    """

    t: float
    regime: str
    speed_rpm: float
    tau_rel: float = math.nan


@dataclass
class Segment:
    """
    A stretch of time over which a reporter named one regime.

    Attributes
    ----------
    start, end : float
        Time of the first and the last report [s since the start of the run].
    regime : str
        The regime (``Regime`` value, or ``'stale'``).
    reports : int
        Number of reports in the stretch.
    speed_rpm : tuple of float
        Rotor speed at the first and the last report (NaN where unknown).
    tau_rel : tuple of float
        Smallest and largest τ_rel reported in the stretch (NaN where none).

    """

    start: float
    end: float
    regime: str
    reports: int
    speed_rpm: Tuple[float, float]
    tau_rel: Tuple[float, float] = (math.nan, math.nan)


def _span(span: Tuple[float, float], value: float) -> Tuple[float, float]:
    """Widen a (min, max) span by a value, ignoring NaN."""
    if math.isnan(value):
        return span
    lo, hi = span
    return (value if math.isnan(lo) else min(lo, value),
            value if math.isnan(hi) else max(hi, value))


def regime_segments(reports: Sequence[Report]) -> List[Segment]:
    """
    Merge time-ordered regime reports into segments of one regime.

    Parameters
    ----------
    reports : sequence of Report
        Reports in time order.

    Returns
    -------
    list of Segment
        One segment per run of equal consecutive regimes.

    """
    segments: List[Segment] = []
    for rep in reports:
        last = segments[-1] if segments else None
        if last is not None and last.regime == rep.regime:
            last.end, last.reports = rep.t, last.reports + 1
            last.speed_rpm = (last.speed_rpm[0], rep.speed_rpm)
        else:
            last = Segment(rep.t, rep.t, rep.regime, 1, (rep.speed_rpm, rep.speed_rpm))
            segments.append(last)
        last.tau_rel = _span(last.tau_rel, rep.tau_rel)
    return segments


def agreement(detector: Sequence[Report], truth: Sequence[Report]) -> Optional[float]:
    """
    Fraction of detector reports that name the regime the sim's ground truth had then.

    Each detector report is compared with the latest ground-truth report at or before
    it; stale reports, reports before the first analysed window and reports before the
    first ground truth do not count.

    Parameters
    ----------
    detector, truth : sequence of Report
        Time-ordered reports.

    Returns
    -------
    float or None
        The fraction, or None if no report could be compared.

    """
    hits = total = 0
    j = -1
    for rep in detector:
        while j + 1 < len(truth) and truth[j + 1].t <= rep.t:
            j += 1
        if j < 0 or rep.regime in (STALE, NO_WINDOW):
            continue
        total += 1
        hits += rep.regime == truth[j].regime
    return hits / total if total else None


def _speed_rpm(values: Mapping[str, str]) -> float:
    """Return the rotor speed [rpm] a status carries, NaN if none."""
    for key in ('speed_rpm', 'rotor_speed_rpm'):
        if key in values:
            return _float(values[key])
    return math.nan


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def report_source(record: Mapping[str, Any]) -> str:
    """
    Tell who sent a listener record.

    Parameters
    ----------
    record : mapping
        One of :attr:`DiagnosticsListener.records`.

    Returns
    -------
    str
        ``'truth'`` for the sim's ground truth (on ``sim/ground_truth``, or its copy on
        /diagnostics), ``'sim'`` for the sim's driver status, ``'detector'`` otherwise.

    """
    name = record['name'].lower()
    if record['topic'] == 'sim/ground_truth' or name.endswith('ground truth'):
        return 'truth'
    if name.endswith(': driver'):
        return 'sim'
    return 'detector'


def split_reports(records: Sequence[Dict[str, Any]], t0: float,
                  machine: str) -> Tuple[List[Report], List[Report]]:
    """
    Sort listener records into the detector's and the sim's regime reports.

    Parameters
    ----------
    records : sequence of dict
        :attr:`DiagnosticsListener.records`.
    t0 : float
        Monotonic time of the start of the run.
    machine : str
        hardware_id of the monitored machine.

    Returns
    -------
    (detector, truth) : two lists of Report
        The detector's regime statuses on /diagnostics (those with a ``regime`` key;
        ``'stale'`` for a STALE level, ``'no_window_yet'`` for an empty regime) and the
        sim's ground truth from ``sim/ground_truth``; the speed is the latest the sim
        reported where a status does not carry its own.

    """
    detector, truth = [], []
    last_rpm = math.nan
    for rec in records:
        source = report_source(rec)
        if rec['hardware_id'] != machine or source == 'sim':
            continue
        values = rec['values']
        rpm = _speed_rpm(values)
        t = rec['wall'] - t0
        if source == 'truth':
            if rec['topic'] == 'sim/ground_truth':
                last_rpm = rpm if not math.isnan(rpm) else last_rpm
                truth.append(Report(t, values.get('regime', ''), last_rpm,
                                    _float(values.get('stick_fraction', 'nan'))))
            continue
        if 'regime' not in values:
            continue  # the detector's other statuses (e.g. its whirl summary)
        regime = STALE if rec['level'] == STALE_LEVEL else (values['regime'] or NO_WINDOW)
        detector.append(Report(t, regime, rpm if not math.isnan(rpm) else last_rpm,
                               _float(values.get('tau_rel', 'nan'))))
    return detector, truth


def format_segments(title: str, segments: Sequence[Segment]) -> List[str]:
    """Lay out segments as aligned lines under a title."""
    lines = [title]
    if not segments:
        return lines + ['    (no reports)']
    for s in segments:
        a, b = (f'{v:.0f}' if math.isfinite(v) else '?' for v in s.speed_rpm)
        lo, hi = s.tau_rel
        tau = '' if math.isnan(lo) else f'  tau_rel {lo:.3f}' + (
            f'-{hi:.3f}' if f'{hi:.3f}' != f'{lo:.3f}' else '')
        lines.append(f'    {s.start:5.1f} s - {s.end:5.1f} s  {s.regime:<20} '
                     f'{s.reports:4d} reports  {a:>5} -> {b:>5} rpm{tau}')
    return lines


def verify_recording(path: Path, rerun: Optional[str] = None) -> Tuple[bool, str]:
    """
    Check an .rrd file with ``rerun rrd verify``.

    Parameters
    ----------
    path : pathlib.Path
        The recording.
    rerun : str, optional
        The rerun program (default: the one beside this interpreter, else on PATH).

    Returns
    -------
    (ok, output) : (bool, str)
        Whether it verified, and what rerun printed.

    """
    rerun = rerun or str(Path(sys.executable).with_name('rerun'))
    if not Path(rerun).is_file():
        rerun = shutil.which('rerun') or 'rerun'
    proc = subprocess.run([rerun, 'rrd', 'verify', str(path)], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    return proc.returncode == 0, (proc.stdout + proc.stderr).strip()


def recording_contents(path: Path) -> Dict[str, Dict[str, int]]:
    """
    Read an .rrd file back with rerun's own API: what each entity holds on each timeline.

    Works with rerun-sdk 0.23 (``rerun.dataframe``) and with the releases that replaced
    it by ``rerun.chunk`` (0.41).

    Parameters
    ----------
    path : pathlib.Path
        The recording.

    Returns
    -------
    dict
        Entity path -> {timeline name: rows on it}; static data counts under 'static'.
        With ``rerun.dataframe`` the rows are the distinct index values.

    """
    out: Dict[str, Dict[str, int]] = {}
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        RrdReader = None  # noqa: N806 - the class, when this rerun has it
    if RrdReader is not None:
        for chunk in RrdReader(str(path)).stream().to_chunks():
            counts = out.setdefault(chunk.entity_path, {})
            for timeline in (['static'] if chunk.is_static else chunk.timeline_names):
                counts[timeline] = counts.get(timeline, 0) + chunk.num_rows
        return out
    import rerun.dataframe as rdf

    recording = rdf.load_recording(str(path))
    schema = recording.schema()
    timelines = [c.name for c in schema.index_columns()]
    for column in schema.component_columns():
        counts = out.setdefault(column.entity_path, {})
        if column.is_static:
            counts['static'] = max(counts.get('static', 0), 1)
            continue
        for timeline in timelines:
            table = recording.view(index=timeline, contents=column.entity_path
                                   ).select().read_all()
            counts[timeline] = max(counts.get(timeline, 0), table.num_rows)
    return out


def critical_speed_rpm(params: Mapping[str, Any]) -> Tuple[float, float]:
    """
    Ω_c (Eq. 19) of the scenario's machine, nondimensional and in rpm.

    Parameters
    ----------
    params : mapping
        Sim parameters; missing ones take the sim's defaults (config/sim.yaml).

    Returns
    -------
    (omega_c, rpm) : (float, float)
        NaN where μ ≤ μ_lim (no pure rolling at any speed).

    """
    from rotor_monitor.core.analytic import critical_speed
    from rotor_monitor.core.params import MachineScale
    from rotor_monitor.sim_config import PARAM_BY_NAME

    def get(name: str) -> Any:
        return params.get(name, PARAM_BY_NAME[name].default)

    e = get('eccentricity_m')
    omega_c = float(critical_speed(get('mu'), get('beta'), get('zeta'), get('gamma'),
                                   get('clearance_m') / e, get('disk_radius_m') / e))
    scale = MachineScale(get('natural_frequency_hz'), e)
    return omega_c, scale.speed_rpm(omega_c)


def warm_up() -> None:
    """
    Compile, or load from numba's cache, the JIT code the nodes run.

    Run once in a child process of the installed package before the nodes start, so that
    a fresh install's first compile does not stall the detector behind a real-time sim.
    """
    import numpy as np

    from rotor_monitor.core.params import MachineScale, RotorParams
    from rotor_monitor.core.simulate import Simulator
    from rotor_monitor.dsp.analyzer import AnalyzerConfig, WindowAnalyzer
    from rotor_monitor.dsp.geometry import ProbePair

    cfg = AnalyzerConfig()
    scale = MachineScale()
    sim = Simulator(RotorParams())
    n = cfg.window.length
    tr = sim.advance(n, scale.omega2 / cfg.sample_rate_hz, omega_end=0.401)
    px, py = ProbePair().to_probes(scale.eccentricity_m * tr.x, scale.eccentricity_m * tr.y)
    WindowAnalyzer(cfg).analyze(np.arange(n) / cfg.sample_rate_hz, px, py, tr.theta)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the demo; see the module docstring.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 if both nodes ran, exited 0 on SIGINT and the recording verified.

    """
    parser = argparse.ArgumentParser(
        prog='scripts/demo', description='Run sim and detector as two processes over DDS '
        'on localhost through a speed ramp across the critical speed, then summarize.')
    parser.add_argument('--scenario', choices=sorted(SCENARIOS), default='runup',
                        help='run-up through Ω_c into dry whip (default) or coast-down '
                             'from backward whirl through Ω_c')
    parser.add_argument('--duration', type=float, default=DURATION_S,
                        help='seconds of sim time to run (default %(default)s)')
    parser.add_argument('--domain-id', type=int, default=DEMO_DOMAIN_ID,
                        help='ROS_DOMAIN_ID of the demo (default %(default)s)')
    parser.add_argument('--recording', type=Path, default=RECORDING,
                        help='where the detector saves the Rerun recording')
    parser.add_argument('--log-dir', type=Path, default=Path('recordings') / 'logs',
                        help='where the node outputs are written')
    args = parser.parse_args(argv)
    scenario = SCENARIOS[args.scenario]

    recording = args.recording.resolve()
    recording.parent.mkdir(parents=True, exist_ok=True)
    if recording.exists():
        recording.unlink()
    env = child_env(args.domain_id)
    print('demo: compiling (or loading the cached) JIT code of the nodes ...', flush=True)
    t_warm = time.monotonic()
    # The installed package, as the nodes import it: run from outside the source tree.
    try:
        subprocess.run([sys.executable, '-c',
                        'from rotor_monitor.demo import warm_up; warm_up()'],
                       env=env, cwd='/', check=True, timeout=600)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
        print(f'demo: the warm-up of the installed package failed: {exc}', file=sys.stderr)
        return 1
    print(f'demo: ready after {time.monotonic() - t_warm:.1f} s', flush=True)
    sim_exe, det_exe = resolve_executable('sim'), resolve_executable('detector')
    machine = scenario['machine_name']
    omega_c, rpm_c = critical_speed_rpm(scenario)
    print(f'demo: sim {sim_exe}\n      detector {det_exe}\n'
          f'      ROS_DOMAIN_ID={args.domain_id}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')
    print(f"demo: ramp {scenario['ramp_start_rpm']:.0f} -> {scenario['ramp_end_rpm']:.0f} rpm "
          f"at {scenario['ramp_rate_rpm_per_s']:.0f} rpm/s, mu = {scenario['mu']}, "
          f"gamma = {scenario['gamma']}; Omega_c = {omega_c:.4f} ({rpm_c:.0f} rpm)")

    listener = DiagnosticsListener(args.domain_id, 'rotor_monitor_demo')
    det_params = {'machine_name': machine, 'mu': scenario['mu'], 'gamma': scenario['gamma'],
                  'rerun_mode': 'save', 'rerun_path': str(recording)}
    sim_params = dict(scenario, duration_s=0.0)
    procs: Dict[str, NodeProcess] = {}
    codes: Dict[str, int] = {}
    try:
        procs['detector'] = NodeProcess(det_exe, ros_args(det_params), env,
                                        args.log_dir / 'detector.log')
        # The detector subscribes before the ramp starts, so it sees the whole ramp.
        first = listener.wait_for(lambda r: r['hardware_id'] == machine, 30.0)
        if first is None and not procs['detector'].running():
            raise RuntimeError('detector exited at start-up:\n' + procs['detector'].output())
        procs['sim'] = NodeProcess(sim_exe, ros_args(sim_params), env,
                                   args.log_dir / 'sim.log')
        # The run starts at the sim's first block (its start-up may compile the core).
        first = None
        while first is None:
            first = listener.wait_for(lambda r: r['topic'] == 'sim/ground_truth', 1.0)
            if first is None and not procs['sim'].running():
                raise RuntimeError('sim exited at start-up:\n' + procs['sim'].output())
        t0 = first['wall']
        shown = ''
        while time.monotonic() - t0 < args.duration:
            for name, proc in procs.items():
                if not proc.running():
                    raise RuntimeError(f'{name} exited early:\n{proc.output()}')
            detector, truth = split_reports(listener.snapshot(), t0, machine)
            if detector and detector[-1].regime != shown:
                t, shown, rpm, _ = detector[-1]
                print(f'demo: {t:5.1f} s  {rpm:5.0f} rpm  detector: {shown}'
                      f"  (sim: {truth[-1].regime if truth else '?'})", flush=True)
            time.sleep(0.2)
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
    except (RuntimeError, LookupError) as exc:
        print(f'demo: {exc}', file=sys.stderr)
        codes['error'] = 1
    finally:
        # The sim first: the detector sees the stream end, then gets its own SIGINT.
        for name in ('sim', 'detector'):
            if name in procs:
                codes[name] = procs[name].stop(signal.SIGINT, timeout=20.0)
        records = listener.snapshot()
        listener.close()

    t0_wall = records[0]['wall'] if records else 0.0
    start = min((r['wall'] for r in records if r['topic'] == 'sim/ground_truth'),
                default=t0_wall)
    detector, truth = split_reports(records, start, machine)
    # Before the sim's first block the detector can only say that it waits for data.
    detector = [r for r in detector if r.t >= 0.0]
    ok, verify_out = verify_recording(recording) if recording.exists() else (False, 'missing')
    size_mb = recording.stat().st_size / 1e6 if recording.exists() else 0.0
    share = agreement(detector, truth)
    lines = ['', f'rotor_monitor demo: {args.duration:.0f} s, '
             f"{scenario['ramp_start_rpm']:.0f} -> {scenario['ramp_end_rpm']:.0f} rpm, "
             f"mu = {scenario['mu']}, gamma = {scenario['gamma']}",
             f'Omega_c (Eq. 19) = {omega_c:.4f}  = {rpm_c:.0f} rpm: pure rolling (dry whip) '
             'is possible above it']
    lines += format_segments('Regimes reported by the detector (/diagnostics):',
                             regime_segments(detector))
    lines += format_segments('Ground truth of the sim (sim/ground_truth):',
                             regime_segments(truth))
    if share is not None:
        lines.append(f'Detector agrees with the ground truth in {100 * share:.0f}% of its '
                     f'{len(detector)} reports')
    lines.append('Exit status after SIGINT: ' + ', '.join(
        f'{n} {codes[n]}' for n in ('sim', 'detector') if n in codes))
    verdict = 'ok' if ok else 'FAILED'
    lines.append(f'Recording: {recording} ({size_mb:.1f} MB, rerun rrd verify: {verdict})')
    lines.append(f'Open it:   .venv/bin/rerun {args.recording}')
    lines.append(f'Node logs: {args.log_dir}/sim.log, {args.log_dir}/detector.log')
    print('\n'.join(lines))
    if not ok:
        print(verify_out, file=sys.stderr)
    good = (not codes.get('error') and codes.get('sim') == 0 and codes.get('detector') == 0
            and ok and bool(detector))
    return 0 if good else 1


if __name__ == '__main__':
    sys.exit(main())
