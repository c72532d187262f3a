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

Nothing of the user's is replaced: a ``--recording`` that exists is refused, and the
previous run's default recording is renamed with the time it was written
(:func:`~rotor_monitor.demo.recording.keep_previous`); only the node logs of the
default ``recordings/logs`` are the demo's to replace.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from rotor_monitor.core.machine import Machine
from rotor_monitor.core.one_line_parser import OneLineParser
from rotor_monitor.demo.processes import (child_env, DEMO_DOMAIN_ID, demo_domain_id,
                                          DiagnosticsListener, domain_id, NodeProcess,
                                          resolve_executable)
from rotor_monitor.demo.recording import keep_previous, verify_recording
from rotor_monitor.demo.summary import (agreement, format_segments, friction_line,
                                        regime_segments, split_reports)
from rotor_monitor.params.spec import ConfigError
from rotor_monitor.viz.sink import run_files

#: Parameters of the scenarios (names of config/machine.yaml and config/sim.yaml).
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
#: The demo's own outputs (``scripts/demo``: the repository's recordings/).
OUTPUT_DIR = Path('recordings')
RECORDING_NAME = 'rotor_monitor.rrd'
LOG_NAMES = ('sim.log', 'detector.log')


def positive_seconds(text: str) -> float:
    """Parse ``--duration``: a finite number of seconds above 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number of seconds: {text!r}') from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'must be a finite number of seconds above 0, '
                                         f'got {text}')
    return value


def domain_id_arg(text: str) -> int:
    """Parse ``--domain-id`` (argparse type): an integer in ROS 2's domain range."""
    try:
        return domain_id(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def check_node_params(sim_params: Mapping[str, Any],
                      det_params: Mapping[str, Any]) -> Optional[str]:
    """
    Check the nodes' parameters as the nodes will, before either is started.

    Parameters
    ----------
    sim_params, det_params : mapping
        The ``-p`` parameters of the sim and of the detector.

    Returns
    -------
    str or None
        ``'<node>: invalid parameter <name>: <reason>'`` (the nodes' own words, from
        their configuration classes), or None if both would start.

    """
    from rotor_monitor.detector.params import DetectorConfig
    from rotor_monitor.sim.params import SimConfig

    for node, config, params in (('sim', SimConfig, sim_params),
                                 ('detector', DetectorConfig, det_params)):
        try:
            config.from_mapping(params)
        except ConfigError as exc:
            return f'{node}: invalid parameter {exc}'
    return None


def exit_line(name: str, proc: NodeProcess, when: str) -> str:
    """Return one line on a node that exited by itself: its status and last output line."""
    lines = [line.strip() for line in proc.output().splitlines() if line.strip()]
    last = lines[-1] if lines else '(no output)'
    return (f'{name} exited {when} with status {proc.popen.poll()}: {last} '
            f'(log: {proc.log_path})')


class StartupError(RuntimeError):
    """A node exited before the run started; the demo has nothing to summarize."""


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


def scenario_machine(params: Mapping[str, Any]) -> Machine:
    """Return the machine of a scenario: its machine parameters, defaults elsewhere."""
    return Machine(**{n: params[n] for n in Machine.field_names() if n in params})


def critical_speed_rpm(params: Mapping[str, Any]) -> Tuple[float, float]:
    """
    Ω_c (Eq. 19) of the scenario's machine, nondimensional and in rpm.

    Parameters
    ----------
    params : mapping
        Scenario parameters; missing machine parameters take the defaults
        (config/machine.yaml).

    Returns
    -------
    (omega_c, rpm) : (float, float)
        NaN where μ ≤ μ_lim (no pure rolling at any speed).

    """
    machine = scenario_machine(params)
    omega_c = machine.critical_speed()
    return omega_c, machine.rpm(omega_c)


def warm_up() -> None:
    """
    Compile, or load from numba's cache, the JIT code the nodes run.

    Run once in a child process of the installed package before the nodes start, so that
    the two do not both compile a fresh install's code at once (each node also warms up
    itself before it starts its clock or subscribes: ``SimCore.warm_up``,
    ``DetectorCore.warm_up``).
    """
    from rotor_monitor.detector.core import DetectorCore
    from rotor_monitor.detector.params import DetectorConfig
    from rotor_monitor.viz import RerunLogger
    from rotor_monitor.sim.core import SimCore
    from rotor_monitor.sim.params import SimConfig

    SimCore.warm_up(SimConfig())
    core = DetectorCore(DetectorConfig(rerun_mode='off', friction_estimation=False),
                        lambda topic, payload: None, lambda level, text: None,
                        rerun=RerunLogger('off'))
    core.warm_up()
    core.close()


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
    parser = OneLineParser(
        prog='scripts/demo', description='Run sim and detector as two processes over DDS '
        'on localhost through a speed ramp across the critical speed, then summarize.')
    parser.add_argument('--scenario', choices=sorted(SCENARIOS), default='runup',
                        help='run-up through Ω_c into dry whip (default) or coast-down '
                             'from backward whirl through Ω_c')
    parser.add_argument('--duration', type=positive_seconds, default=DURATION_S,
                        help='seconds of sim time to run (default %(default)s)')
    parser.add_argument('--domain-id', type=domain_id_arg, default=None,
                        help='ROS_DOMAIN_ID of the demo (default: $ROS_DOMAIN_ID if set, '
                             f'else $ROTOR_MONITOR_DEMO_DOMAIN_ID, else {DEMO_DOMAIN_ID})')
    parser.add_argument('--output-dir', type=Path, default=OUTPUT_DIR,
                        help="the demo's own outputs (default %(default)s): "
                             f'OUTPUT_DIR/{RECORDING_NAME}, a previous one there renamed with '
                             'the time it was written, and OUTPUT_DIR/logs, replaced')
    parser.add_argument('--recording', type=Path, default=None,
                        help='where the detector saves the Rerun recording instead; it must '
                             'not exist yet')
    parser.add_argument('--typed-mu', type=float, default=None,
                        help="the mu typed into the detector (default: the sim's); the "
                             'detector estimates mu from the windows and flags a typed mu '
                             'far from it')
    parser.add_argument('--log-dir', type=Path, default=None,
                        help=f"where the node outputs ({', '.join(LOG_NAMES)}) are written "
                             'instead; they must not exist yet')
    args = parser.parse_args(argv)
    scenario = SCENARIOS[args.scenario]
    if args.domain_id is None:
        try:
            args.domain_id = demo_domain_id()
        except ValueError as exc:
            parser.error(str(exc))

    # Explicit paths are the user's: refused if taken (a recording's rotations count, the
    # detector would record elsewhere then, see viz.sink.fresh_path).
    if args.recording is not None:
        taken = run_files(str(args.recording.resolve()))
        if taken:
            parser.error(f'--recording {args.recording}: {taken[0]} exists; the demo does '
                         'not replace it, name a new file')
    if args.log_dir is not None:
        taken = [args.log_dir / n for n in LOG_NAMES if (args.log_dir / n).exists()]
        if taken:
            parser.error(f'--log-dir {args.log_dir}: {taken[0]} exists; the demo does not '
                         'replace it, name a new directory')
    recording = (args.recording or args.output_dir / RECORDING_NAME).resolve()
    log_dir = args.log_dir or args.output_dir / 'logs'
    # One machine for both nodes, as config/machine.yaml gives it to both.
    machine_params = {n: v for n, v in scenario.items() if n in Machine.field_names()}
    det_params = dict(machine_params, rerun_mode='save', rerun_path=str(recording))
    if args.typed_mu is not None:
        det_params['mu'] = float(args.typed_mu)
    sim_params = dict(scenario, duration_s=0.0)
    # The nodes' own checks, before anything starts: a node that refuses its parameters
    # at start-up would otherwise leave a summary of nothing.
    problem = check_node_params(sim_params, det_params)
    if problem is not None:
        parser.error(problem)
    for directory in (recording.parent, log_dir):
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            parser.error(f'cannot create the directory {directory}: {exc.strerror}')
    for old, new in keep_previous(recording):
        print(f'demo: the previous recording {old.name} is kept as {new}', flush=True)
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
    except KeyboardInterrupt:  # Ctrl-C before any node started: nothing to stop
        print('demo: interrupted during the warm-up', file=sys.stderr)
        return 130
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
    procs: Dict[str, NodeProcess] = {}
    codes: Dict[str, int] = {}
    try:
        procs['detector'] = NodeProcess(det_exe, ros_args(det_params), env,
                                        log_dir / 'detector.log')
        # The detector subscribes before the ramp starts, so it sees the whole ramp; an
        # exit at start-up is reported at once, not after the 30 s.
        deadline = time.monotonic() + 30.0
        first = None
        while first is None and time.monotonic() < deadline:
            first = listener.wait_for(lambda r: r['hardware_id'] == machine, 1.0)
            if first is None and not procs['detector'].running():
                raise StartupError(exit_line('detector', procs['detector'], 'at start-up'))
        procs['sim'] = NodeProcess(sim_exe, ros_args(sim_params), env,
                                   log_dir / 'sim.log')
        # The run starts at the sim's first block (its start-up may compile the core).
        first = None
        while first is None:
            first = listener.wait_for(lambda r: r['topic'] == 'sim/ground_truth', 1.0)
            if first is None and not procs['sim'].running():
                raise StartupError(exit_line('sim', procs['sim'], 'at start-up'))
        t0 = first['wall']
        shown = ''
        shown_friction, last_friction = '', -1.0
        while time.monotonic() - t0 < args.duration:
            for name, proc in procs.items():
                if not proc.running():
                    raise RuntimeError(exit_line(name, proc, 'during the run'))
            detector, truth = split_reports(listener.snapshot(), t0, machine)
            if detector and detector[-1].regime != shown:
                t, shown, rpm, _ = detector[-1]
                print(f'demo: {t:5.1f} s  {rpm:5.0f} rpm  detector: {shown}'
                      f"  (sim: {truth[-1].regime if truth else '?'})", flush=True)
            # The friction estimate and the margin to dry whip, every 2 s of the run.
            if time.monotonic() - last_friction >= 2.0:
                line = friction_line(listener.snapshot(), t0, machine)
                if line is not None and line != shown_friction:
                    print(f'demo: {line}', flush=True)
                    shown_friction, last_friction = line, time.monotonic()
            time.sleep(0.2)
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
    except (RuntimeError, LookupError) as exc:
        print(f'demo: {exc}', file=sys.stderr, flush=True)
        codes['error'] = 1
        if isinstance(exc, StartupError):
            codes['startup'] = 1
    finally:
        # Which nodes ended by themselves, before the stop below (its status is theirs).
        crashed = {name for name, proc in procs.items() if not proc.running()}
        # The sim first: the detector sees the stream end, then gets its own SIGINT.
        for name in ('sim', 'detector'):
            if name in procs:
                codes[name] = procs[name].stop(signal.SIGINT, timeout=20.0)
        records = listener.snapshot()
        listener.close()
    if codes.get('startup'):
        return 1

    t0_wall = records[0]['wall'] if records else 0.0
    start = min((r['wall'] for r in records if r['topic'] == 'sim/ground_truth'),
                default=t0_wall)
    detector, truth = split_reports(records, start, machine)
    # Before the sim's first block the detector can only say that it waits for data.
    detector = [r for r in detector if r.t >= 0.0]
    written = recording.is_file() and recording.stat().st_size > 0
    ok, verify_out = verify_recording(recording) if written else (False, '')
    size_mb = recording.stat().st_size / 1e6 if written else 0.0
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
    line = friction_line(records, start, machine)
    if line is not None:
        lines.append(f'Friction estimate at the end: {line}')
    if share is not None:
        lines.append(f'Detector agrees with the ground truth in {100 * share:.0f}% of its '
                     f'{len(detector)} reports')
    lines.append('Exit status after SIGINT: ' + ', '.join(
        f'{n} {codes[n]}' + (' (had exited by itself)' if n in crashed else '')
        for n in ('sim', 'detector') if n in codes))
    if written:
        verdict = 'ok' if ok else 'FAILED'
        lines.append(f'Recording: {recording} ({size_mb:.1f} MB, rerun rrd verify: {verdict})')
        lines.append(f'Open it:   .venv/bin/rerun {recording}')
    else:
        lines.append(f'Recording: none written at {recording}')
    lines.append(f'Node logs: {log_dir}/sim.log, {log_dir}/detector.log')
    print('\n'.join(lines))
    if written and not ok:
        print(verify_out, file=sys.stderr)
    good = (not codes.get('error') and codes.get('sim') == 0 and codes.get('detector') == 0
            and ok and bool(detector))
    return 0 if good else 1


if __name__ == '__main__':
    sys.exit(main())
