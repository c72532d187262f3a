#!/usr/bin/env python3
"""
Speed of the detector: per-window cost, real-time factor, and what Rerun logging adds.

Input: the simulator's probe stream (the paper's Fig. 6 machine, Ω = 0.4, μ = 0.2, stick–
slip backward whirl, 1 µm probe noise, probes at 45°/135°, 10 kHz, blocks of 2048),
encoded once as the PointCloud2 messages the sim publishes.

Part 1, in process: the messages go through :class:`rotor_monitor.detector.core.DetectorCore`
(decode, stream checks, sliding windows of 4096 with 50 % overlap, the DSP pipeline,
status, spectrum and whirl messages), alternately with Rerun off and with Rerun saving to
a file, in interleaved rounds so that the load of the shared machine hits both alike.
CPU time is the process's (all threads, so the Rerun SDK's encoder and writer threads
count).  Printed: median per-window time of the DSP pipeline and of the whole detector,
the real-time factor (signal seconds per CPU second), and Rerun's CPU overhead.  A third
run per round has the friction estimator (rotor_monitor.detector.friction, on by
default: its thread and the core columns count) switched off, with Rerun off, and a
fourth the same with Rerun saving: the difference of those two is Rerun's cost without
the estimator's run-to-run variance (its core columns), printed beside the first figure.

Part 2, over DDS: the detector runs as its own process (scripts/detector, as ``ros2 run``
starts it) and this process publishes the same messages on ``probes`` (reliable, deep
queue) as fast as it takes them; the detector's CPU time is read from /proc.  Printed:
its real-time factor with Rerun off and saving.

Part 3, at real time (``--real-time``, 20 s; ``--real-time-rounds`` interleaved rounds, 2):
the detector core fed one block per block duration, as a live detector is, with Rerun
off and saving, the estimator off and on.
Parts 1 and 2 run many times faster than real time, and the views (orbit, spectrum,
cascade), limited to ``rerun_view_rate_hz`` per second of wall time, are then few: this
part is what Rerun costs a live detector.

Targets (issue 4): DSP ≤ 0.5 ms median per window of 4096; the detector keeps up with at
least 100× real time at 10 kHz; Rerun adds at most 20 % CPU time (issue 12).

Run from the repository root:  .venv/bin/python benchmarks/bench_detector.py
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Sequence

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

# The detector as its node runs it: the node's launcher sets OpenBLAS's threads before
# NumPy loads (without it OpenBLAS's idle workers spin on the other core after each call).
from rotor_monitor.ros.executable import BLAS_THREADS  # noqa: E402, I100 (stdlib only)
os.environ.setdefault('OPENBLAS_NUM_THREADS', BLAS_THREADS)

import numpy as np  # noqa: E402, I100

from rotor_monitor.core.simulate import Simulator  # noqa: E402
sys.path.insert(0, str(REPO / 'test'))
from rotor_monitor.detector.core import DetectorCore  # noqa: E402
from rotor_monitor.detector.params import DetectorConfig  # noqa: E402
from rotor_monitor.interface.messages import encode_block  # noqa: E402
from rotor_monitor.sim.params import SimConfig  # noqa: E402
from rotor_monitor.sim.probes import keyphasor_phase, ProbeModel  # noqa: E402

BLOCK = 2048
FS = 10000.0
WARMUP_BLOCKS = 8  # blocks a detector process gets before its CPU time is measured
VIEW_RATE_HZ = DetectorConfig().rerun_view_rate_hz  # the detector's default
FIRST_NS = 1_700_000_000_000_000_000  # stamp of the measured stream's first block
PREFIX_S = 10.0  # signal a detector gets before the steady-state measurement [s]


def make_stream(seconds: float, rpm: float = 2400.0, mu: float = 0.2,
                first_ns: int = FIRST_NS) -> List[Any]:
    """Simulate ``seconds`` of probe blocks (after a 2 s transient) as PointCloud2."""
    cfg = SimConfig(speed_rpm=rpm, mu=mu, block_size=BLOCK)
    sim = Simulator(cfg.rotor_params(rpm), start='backward')
    probe = ProbeModel(cfg)
    sim.advance(int(2.0 * FS), cfg.dt_tau)
    t_off = np.arange(BLOCK) / FS
    msgs = []
    for k in range(int(seconds * FS / BLOCK)):
        traj = sim.advance(BLOCK, cfg.dt_tau)
        x, y = probe.measure(traj.x, traj.y, traj.theta)
        stamp = first_ns + int(round(k * BLOCK * 1e9 / FS))
        msgs.append(encode_block(stamp, t_off, x, y, keyphasor_phase(traj.theta)))
    return msgs


class Clock:
    """A fake monotonic clock that advances 1 ms per call (no staleness, no throttling)."""

    def __init__(self) -> None:
        """Start at 0."""
        self.t = 0.0

    def __call__(self) -> float:
        """Return the time and advance it."""
        self.t += 1e-3
        return self.t


def run_core(msgs: List[Any], rerun: str, path: str, friction: bool = True,
             view_rate_hz: float = VIEW_RATE_HZ, prefix: Sequence[Any] = ()
             ) -> Dict[str, float]:
    """
    Feed all messages to a fresh DetectorCore; return CPU/wall time and counters.

    With ``friction`` the μ estimator runs in its thread (the default configuration); its
    queue is drained and its core columns finished before the CPU time is read, so all
    of its work counts.  ``thread_cpu`` is the detector's own thread (its hot path).
    ``prefix`` (earlier blocks of the same machine) is fed first and not timed: the
    estimator's one-time core columns for the speed are then computed, as in a detector
    that has been running.
    """
    cfg = DetectorConfig(rerun_mode=rerun, rerun_path=path, rerun_max_file_mb=0.0,
                         friction_estimation=friction, rerun_view_rate_hz=view_rate_hz)
    logger = cfg.rerun_logger()
    core = DetectorCore(cfg, lambda topic, msg: None, lambda level, text: None,
                        rerun=logger, clock=Clock())
    core.warm_up()  # as the node does before it listens (compiles or loads the kernels)
    for m in prefix:
        core.on_probes(m)
    if prefix and core.friction is not None:
        core.friction.sync()
    per_window: List[float] = []
    c0, w0, t0 = time.process_time(), time.perf_counter(), time.thread_time()
    windows = 0
    for m in msgs:
        b0 = time.perf_counter()
        n = core.on_probes(m)
        if n:
            per_window.append((time.perf_counter() - b0) / n)
        windows += n
    logger.close()  # flushing the recording is part of Rerun's cost
    t1 = time.thread_time()
    dropped = 0.0
    if core.friction is not None:
        core.friction.sync()
        dropped = core.friction.latest.dropped
    c1, w1 = time.process_time(), time.perf_counter()
    core.close()
    return {'cpu': c1 - c0, 'wall': w1 - w0, 'windows': windows, 'thread_cpu': t1 - t0,
            'friction_dropped': dropped,
            'dsp_cpu': core.analysis_s, 'per_window_median': statistics.median(per_window),
            'faults': core.faults.total(), 'regime': core.status.last.regime.value}


def dsp_median(msgs: List[Any], windows: int = 200) -> float:
    """Median wall time of WindowAnalyzer.analyze on the stream's windows [s]."""
    from rotor_monitor.dsp import SlidingWindows, WindowAnalyzer
    from rotor_monitor.interface.probe_stream import decode_block

    cfg = DetectorConfig(rerun_mode='off')
    an = WindowAnalyzer(cfg.analyzer_config())
    sw = SlidingWindows(cfg.window, FS)
    ws = []
    for m in msgs:
        b = decode_block(m)
        ws.extend(sw.push(b.t, b.x, b.y, b.phase))
        if len(ws) >= windows:
            break
    times = []
    for w in ws:
        t0 = time.perf_counter()
        an.analyze(w.t, w.probe_x, w.probe_y, w.phase)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# ------------------------------------------------------------------------------ over DDS

def _proc_cpu(pid: int) -> float:
    """User + system CPU time of a process and its threads [s] (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_dds(msgs: List[Any], rerun: str, path: str, domain_id: int,
            view_rate_hz: float = VIEW_RATE_HZ) -> Dict[str, float]:
    """Run scripts/detector as a process, publish the messages to it, measure its CPU."""
    import rclpy
    from rclpy.context import Context
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from rotor_monitor.demo.processes import child_env, status_values
    from rotor_monitor.interface.messages import DiagnosticArray, PointCloud2

    env = child_env(domain_id)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO), env.get('PYTHONPATH', '')])
    args = [sys.executable, str(REPO / 'scripts' / 'detector'), '--ros-args',
            '-p', f'rerun_mode:={rerun}', '-p', f'rerun_path:={path}',
            '-p', 'rerun_max_file_mb:=0.0', '-p', 'reliable:=true', '-p', 'qos_depth:=2000',
            '-p', 'stale_timeout_s:=30.0', '-p', 'diagnostics_period_s:=0.2',
            '-p', 'machine_name:=bench', '-p', f'rerun_view_rate_hz:={float(view_rate_hz)}']
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, stdin=subprocess.DEVNULL, start_new_session=True)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('bench_feeder', context=context)
    qos = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(PointCloud2, 'probes', qos)
    got = {'blocks': 0}

    def on_diag(arr: Any) -> None:
        for s in arr.status:
            if s.hardware_id == 'bench':
                got['blocks'] = max(got['blocks'], int(status_values(s).get('blocks', 0)))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, qos)
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() == 0 or node.count_publishers('/diagnostics') == 0:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError('detector did not start:\n' + (proc.stdout.read() or ''))
            ex.spin_once(timeout_sec=0.05)
        # Warm-up: the first blocks pay one-time costs (numba may compile on the first
        # window); the CPU clock starts once they are analysed.
        warm = WARMUP_BLOCKS
        for m in msgs[:warm]:
            pub.publish(m)
        deadline = time.monotonic() + 120
        while got['blocks'] < warm and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        cpu0, w0 = _proc_cpu(proc.pid), time.perf_counter()
        for m in msgs[warm:]:
            pub.publish(m)
            ex.spin_once(timeout_sec=0.0)
        deadline = time.monotonic() + 300
        while got['blocks'] < len(msgs) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        cpu1, w1 = _proc_cpu(proc.pid), time.perf_counter()
    finally:
        proc.send_signal(2)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # never leave the detector running
            proc.kill()
            proc.communicate()
        ex.shutdown()
        node.destroy_node()
        context.try_shutdown()
    return {'cpu': cpu1 - cpu0, 'wall': w1 - w0, 'blocks': got['blocks'],
            'exit': proc.returncode}


def run_paced(msgs: List[Any], rerun: str, path: str, friction: bool,
              view_rate_hz: float = VIEW_RATE_HZ) -> float:
    """
    Feed the messages at real time (one block per block duration); return the CPU time.

    What a live detector costs: the views are rate-limited by the wall clock
    (``rerun_view_rate_hz``), so a faster-than-real-time run draws far fewer of them.
    """
    cfg = DetectorConfig(rerun_mode=rerun, rerun_path=path, rerun_max_file_mb=0.0,
                         friction_estimation=friction, rerun_view_rate_hz=view_rate_hz)
    logger = cfg.rerun_logger()
    core = DetectorCore(cfg, lambda topic, msg: None, lambda level, text: None,
                        rerun=logger)
    core.warm_up()
    for m in msgs[:WARMUP_BLOCKS]:
        core.on_probes(m)
    c0, t0 = time.process_time(), time.monotonic()
    for k, m in enumerate(msgs[WARMUP_BLOCKS:]):
        late = t0 + k * BLOCK / FS - time.monotonic()
        if late > 0:
            time.sleep(late)
        core.on_probes(m)
    logger.close()
    if core.friction is not None:
        core.friction.sync()
    cpu = time.process_time() - c0
    core.close()
    return cpu


def main() -> int:
    """Run the parts and print the figures; exit status 1 if a target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0,
                        help='signal duration per run [s] (default 60)')
    parser.add_argument('--rounds', type=int, default=4, help='interleaved rounds (4)')
    parser.add_argument('--no-dds', action='store_true', help='skip part 2')
    parser.add_argument('--real-time', type=float, default=20.0, metavar='SECONDS',
                        help='part 3: signal fed at real time per run [s] (0 skips; 20)')
    parser.add_argument('--real-time-rounds', type=int, default=2, metavar='N',
                        help='part 3: interleaved rounds of its four runs (2)')
    parser.add_argument('--view-rate', type=float, default=VIEW_RATE_HZ, metavar='HZ',
                        help="rerun_view_rate_hz of every run (default: the detector's, "
                        f'{VIEW_RATE_HZ:g})')
    args = parser.parse_args()

    t0 = time.perf_counter()
    msgs = make_stream(args.seconds)
    signal_s = len(msgs) * BLOCK / FS
    for m in msgs[:WARMUP_BLOCKS]:  # one-time costs (numba compilation) before timing
        DetectorCore(DetectorConfig(rerun_mode='off'), lambda t, x: None,
                     lambda level, text: None, clock=Clock()).on_probes(m)
    print(f'rerun_view_rate_hz {args.view_rate:g}; stream: {len(msgs)} blocks of {BLOCK} = '
          f'{signal_s:.1f} s at {FS:g} Hz (simulated in {time.perf_counter() - t0:.1f} s)')
    tmp = tempfile.mkdtemp(prefix='bench_detector_')
    ok = True

    dsp = dsp_median(msgs)
    print(f'DSP pipeline alone (WindowAnalyzer.analyze, 4096 samples): median '
          f'{dsp * 1e3:.3f} ms per window (target <= 0.5 ms)')
    ok &= dsp <= 0.5e-3

    res: Dict[str, List[Dict[str, float]]] = {'off': [], 'save': [], 'nofriction': [],
                                              'save_nofriction': []}
    for r in range(args.rounds):
        order = ('off', 'save', 'nofriction', 'save_nofriction')
        for mode in order if r % 2 == 0 else order[::-1]:
            res[mode].append(run_core(msgs, 'save' if mode.startswith('save') else 'off',
                                      os.path.join(tmp, f'{mode}_{r}.rrd'),
                                      friction=not mode.endswith('nofriction'),
                                      view_rate_hz=args.view_rate))
    # The friction estimator (issue 16) side by side, both with Rerun off.
    rtf = {m: signal_s / statistics.median(x['cpu'] for x in res[m])
           for m in ('off', 'nofriction')}
    hot = {m: signal_s / statistics.median(x['thread_cpu'] for x in res[m])
           for m in ('off', 'nofriction')}
    fr = [a['cpu'] / b['cpu'] for a, b in zip(res['off'], res['nofriction'])]
    print(f'friction estimation, rerun off: process {rtf["off"]:6.1f}x real time with, '
          f'{rtf["nofriction"]:6.1f}x without (CPU ratio per round '
          f'{", ".join(f"{x:.3f}" for x in fr)}); detector thread alone {hot["off"]:6.1f}x '
          f'with, {hot["nofriction"]:6.1f}x without; observations dropped '
          f'{int(max(x["friction_dropped"] for x in res["off"]))}')
    for mode in ('off', 'save', 'nofriction'):
        cpu = statistics.median(x['cpu'] for x in res[mode])
        pw = statistics.median(x['per_window_median'] for x in res[mode])
        w = res[mode][0]['windows']
        label = 'off, friction estimation off' if mode == 'nofriction' else mode
        print(f'detector core, rerun {label:4s}: {w} windows, {pw * 1e3:.3f} ms median per '
              f'window (wall, whole detector), CPU {cpu:.2f} s for {signal_s:.1f} s of '
              f'signal = {signal_s / cpu:6.1f}x real time; last regime '
              f'{res[mode][0]["regime"]}, {int(res[mode][0]["faults"])} input faults')
    ratios = [s['cpu'] / o['cpu'] for s, o in zip(res['save'], res['off'])]
    over = statistics.median(ratios) - 1.0
    rtf_off = signal_s / statistics.median(x['cpu'] for x in res['off'])
    rtf_save = signal_s / statistics.median(x['cpu'] for x in res['save'])
    size = sum(f.stat().st_size for f in Path(tmp).glob('save_[0-9]*.rrd'))
    size /= max(1, args.rounds)
    print(f'Rerun save adds {100 * over:.1f} % CPU time (per-round ratios '
          f'{", ".join(f"{x:.3f}" for x in ratios)}; target <= 20 %); recording '
          f'{size / 1e6:.1f} MB per {signal_s:.0f} s')
    # The same cost measured without the estimator's thread, whose core columns vary by
    # +-0.1-0.3 s from run to run on a loaded machine (more than Rerun's whole cost), over
    # the default detector's CPU time: Rerun's share without that noise.
    added = [s['cpu'] - o['cpu'] for s, o in zip(res['save_nofriction'], res['nofriction'])]
    cost = statistics.median(added)
    base = statistics.median(x['cpu'] for x in res['off'])
    bare = statistics.median(x['cpu'] for x in res['nofriction'])
    print(f'Rerun save measured with the friction estimator off: +{cost:.3f} s CPU per run '
          f'(per round {", ".join(f"{x:.3f}" for x in added)}) = {100 * cost / base:.1f} % '
          f"of the default detector's CPU time ({100 * cost / bare:.1f} % of the detector "
          'without the estimator)')
    ok &= over <= 0.20 and rtf_off >= 100.0 and rtf_save >= 100.0
    # The runs above start cold: the estimator computes its core columns for the speed
    # (about 0.2 s CPU each, once per speed bin and γ) inside the measured minute.
    prefix = make_stream(PREFIX_S, first_ns=FIRST_NS - int(round((PREFIX_S + 1.0) * 1e9)))
    steady = [run_core(msgs, 'off', os.path.join(tmp, f'steady_{r}.rrd'), prefix=prefix)
              for r in range(max(2, args.rounds // 2))]
    rtf_steady = signal_s / statistics.median(x['cpu'] for x in steady)
    print(f'steady state, rerun off: {rtf_steady:6.1f}x real time (the estimator columns '
          f'for this speed computed in a {PREFIX_S:g} s prefix, as in a detector that has '
          f'been running; cold start above {rtf_off:.1f}x)')

    if not args.no_dds:
        from support.domains import reserve_domain_id
        dds: Dict[str, List[Dict[str, float]]] = {'off': [], 'save': []}
        # A ROS_DOMAIN_ID given in the environment is used (still locked against other
        # users of reserve_domain_id); otherwise a free one of the test range.
        mine = os.environ.get('ROS_DOMAIN_ID', '').strip()
        with reserve_domain_id(*([[int(mine)]] if mine.isdigit() else [])) as domain_id:
            for r in range(max(1, args.rounds // 2)):
                for mode in ('off', 'save') if r % 2 == 0 else ('save', 'off'):
                    d = run_dds(msgs, mode, os.path.join(tmp, f'dds_{mode}.rrd'), domain_id,
                                args.view_rate)
                    dds[mode].append(d)
                    ok &= d['blocks'] == len(msgs) and d['exit'] == 0
        measured_s = (len(msgs) - WARMUP_BLOCKS) * BLOCK / FS
        for mode in ('off', 'save'):
            cpu = statistics.median(d['cpu'] for d in dds[mode])
            runs = ', '.join(f'{x["cpu"]:.2f}' for x in dds[mode])
            d = dds[mode][-1]
            print(f'detector process over DDS, rerun {mode:4s}: {int(d["blocks"])}/'
                  f'{len(msgs)} blocks analysed, detector CPU {cpu:.2f} s for the last '
                  f'{measured_s:.1f} s = {measured_s / cpu:6.1f}x real time (median of '
                  f'{len(dds[mode])}; per run {runs} s), exit status {d["exit"]}')
        rtf = measured_s / statistics.median(d['cpu'] for d in dds['save'])
        over = statistics.median(s['cpu'] / o['cpu'] for s, o in zip(dds['save'], dds['off']))
        print(f'over DDS, Rerun save adds {100 * (over - 1):.1f} % to the process CPU time')
        ok &= rtf >= 100.0
    if args.real_time > 0:
        paced = msgs[:WARMUP_BLOCKS + int(args.real_time * FS / BLOCK)]
        live_s = (len(paced) - WARMUP_BLOCKS) * BLOCK / FS
        # Interleaved rounds: one 20 s run per side varied by +-50 % between days.
        cpu: Dict[tuple, List[float]] = {}
        arms = [(friction, mode) for friction in (False, True) for mode in ('off', 'save')]
        for r in range(max(1, args.real_time_rounds)):
            for friction, mode in arms if r % 2 == 0 else arms[::-1]:
                cpu.setdefault((friction, mode), []).append(run_paced(
                    paced, mode, os.path.join(tmp, f'paced_{mode}_{friction}_{r}.rrd'),
                    friction, args.view_rate))
        med = {k: statistics.median(v) for k, v in cpu.items()}
        added = [s - o for s, o in zip(cpu[False, 'save'], cpu[False, 'off'])]
        cost = statistics.median(added)
        print(f'at real time ({live_s:.1f} s, views at most {args.view_rate:g} per s, median '
              f'of {len(added)} interleaved rounds): detector CPU {med[False, "off"]:.3f} s '
              f'(friction estimation off), {med[True, "off"]:.3f} s (on); Rerun save adds '
              f'{cost:.3f} s (per round {", ".join(f"{x:.3f}" for x in added)}) = '
              f'{100 * cost / med[False, "off"]:.0f} % of the detector without the estimator '
              f'(with it: +{med[True, "save"] - med[True, "off"]:.3f} s = '
              f'{100 * (med[True, "save"] / med[True, "off"] - 1):.0f} %; target <= 20 %)')
        ok &= cost <= 0.20 * med[False, 'off']
    for f in Path(tmp).glob('*.rrd'):
        f.unlink()
    os.rmdir(tmp)
    print('targets met' if ok else 'TARGET MISSED')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
