#!/usr/bin/env python3
"""
Sustained sample throughput of the sim node with pacing off, against the core alone.

Both run in this process, on one CPU, in alternating rounds of the same number of
blocks, so that the load of the machine affects them alike:

* core: ``Simulator.advance(block_size, dt)`` with the parameters of the node;
* node: ``SimNode.run_fast`` (the code path of ``rate_factor: 0``): integration, probe
  model with noise, packing, publishing probes, rotor_state, sim/ground_truth, /clock
  and (throttled) /diagnostics, serving the executor every 10 ms.

By default a subscriber in a second process receives the probe stream (so DDS really
delivers it) and reports how many blocks it got.  The figures printed are throughput in
samples/s and in multiples of real time, and the node's overhead over the core
``(t_node − t_core) / t_core`` per round (median and best).  Targets (issue 3): overhead
≤ 30 % and ≥ 100× real time at the default settings.

    .venv/bin/python benchmarks/bench_sim_node.py [--rounds 5] [--blocks 40]
        [--block-size N] [--no-subscriber] [-p name:=value ...]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
for _path in (REPO, REPO / 'test'):  # the sources, and the tests' helpers
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from rotor_monitor.demo.processes import child_env  # noqa: E402
from support.domains import reserve_domain_id  # noqa: E402, I100

_SUBSCRIBER = r"""
import signal, sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import qos_profile_sensor_data
from rotor_monitor.interface.messages import PointCloud2
from rotor_monitor.interface.probe_stream import decode_block
rclpy.init()
node = rclpy.create_node('bench_probe_listener')
got = {'n': 0, 'samples': 0, 'last': None, 'gaps': 0}
def on_block(msg):
    blk = decode_block(msg)
    if got['last'] is not None and blk.stamp_ns != got['last']:
        got['gaps'] += 1
    got['last'] = blk.end_ns
    got['n'] += 1
    got['samples'] += len(blk)
node.create_subscription(PointCloud2, 'probes', on_block, qos_profile_sensor_data)
print('ready', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print(f"received {got['n']} {got['samples']} {got['gaps']}", flush=True)
rclpy.try_shutdown()
"""


def _parse_overrides(items: list) -> list:
    from rclpy.parameter import Parameter
    out = []
    for item in items:
        name, _, text = item.partition(':=')
        for cast in (int, float):
            try:
                value = cast(text)
                break
            except ValueError:
                continue
        else:
            value = {'true': True, 'false': False}.get(text.lower(), text)
        out.append(Parameter(name, value=value))
    return out


def main() -> int:
    """Run the benchmark and print the figures; exit status 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=5)
    ap.add_argument('--blocks', type=int, default=20, help='blocks per round and side')
    ap.add_argument('--block-size', type=int, default=None)
    ap.add_argument('--no-subscriber', action='store_true')
    ap.add_argument('--chunk', type=int, default=2, help='blocks per alternation')
    ap.add_argument('--cpu', type=int, default=None,
                    help='CPU to pin this process to (default: the first allowed one)')
    ap.add_argument('-p', dest='params', action='append', default=[],
                    help='node parameter override name:=value')
    args = ap.parse_args()

    with reserve_domain_id() as domain_id:
        env = child_env(domain_id)
        os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID',
                                               'ROS_AUTOMATIC_DISCOVERY_RANGE')})
        os.environ.pop('ROS_STATIC_PEERS', None)
        sub = None
        if not args.no_subscriber:
            env['PYTHONPATH'] = os.pathsep.join([str(REPO), env.get('PYTHONPATH', '')])
            sub = subprocess.Popen([sys.executable, '-c', _SUBSCRIBER], env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                   text=True, stdin=subprocess.DEVNULL,
                                   start_new_session=True)
            line = sub.stdout.readline()
            if 'ready' not in line:
                print(f'subscriber failed: {line}', file=sys.stderr)
                return 1
        # Pinned after the subscriber started, so that it may use another CPU.
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {args.cpu if args.cpu is not None else cpus[0]})
        try:
            return _run(args, sub)
        finally:
            if sub is not None and sub.poll() is None:
                sub.kill()
                sub.wait(10)


def _run(args: argparse.Namespace, sub) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rotor_monitor.core.simulate import Simulator
    from rotor_monitor.sim.node import SimNode

    rclpy.init()
    overrides = [Parameter('rate_factor', value=0.0)] + _parse_overrides(args.params)
    if args.block_size:
        overrides.append(Parameter('block_size', value=args.block_size))
    node = SimNode(parameter_overrides=overrides)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    cfg = node.config
    core = Simulator(cfg.rotor_params(node.speed_rpm), start=cfg.initial_whirl)
    n, dt = cfg.block_size, cfg.dt_tau
    if sub is not None:  # let discovery match the subscriber before timing
        deadline = time.monotonic() + 10.0
        while node.count_subscribers('probes') == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    # Warm-up: numba dispatch, first DDS writes.
    node.run_fast(executor, max_blocks=3)
    for _ in range(3):
        core.advance(n, dt)

    # Alternate short chunks so that both sides see the same machine load; time them by
    # the CPU time of this process (all its threads, DDS included) and by the wall clock.
    chunk = max(1, min(args.chunk, args.blocks))
    cpu = {'core': 0.0, 'node': 0.0}
    wall = {'core': 0.0, 'node': 0.0}
    rounds_cpu = []
    published = 0
    for _ in range(args.rounds):
        rc = {'core': 0.0, 'node': 0.0}
        done = 0
        while done < args.blocks:
            k = min(chunk, args.blocks - done)
            c0, w0 = time.process_time(), time.perf_counter()
            for _ in range(k):
                core.advance(n, dt)
            c1, w1 = time.process_time(), time.perf_counter()
            published += node.run_fast(executor, max_blocks=k)
            c2, w2 = time.process_time(), time.perf_counter()
            rc['core'] += c1 - c0
            rc['node'] += c2 - c1
            wall['core'] += w1 - w0
            wall['node'] += w2 - w1
            done += k
        for side in rc:
            cpu[side] += rc[side]
        rounds_cpu.append((rc['node'] - rc['core']) / rc['core'])
    samples = args.rounds * args.blocks * n
    sim_s = samples / cfg.sample_rate_hz
    over_cpu = (cpu['node'] - cpu['core']) / cpu['core']
    over_wall = (wall['node'] - wall['core']) / wall['core']
    med = statistics.median(rounds_cpu)
    print(f'settings: {cfg.sample_rate_hz:g} Hz, block {n}, profile {cfg.profile} '
          f'{node.speed_rpm:g} rpm, mu {cfg.mu:g}, noise {cfg.noise_m_rms:g} m, '
          f'cpu {sorted(os.sched_getaffinity(0))}; {args.rounds} rounds x {args.blocks} '
          f'blocks per side, alternating in chunks of {chunk} ({sim_s:g} s simulated per '
          'side)')
    for label, t in (('CPU time', cpu), ('wall time', wall)):
        rc, rn = samples / t['core'], samples / t['node']
        print(f'{label:9s}: core alone {rc:10.0f} samples/s = {rc / cfg.sample_rate_hz:6.1f}x '
              f'real time; sim node {rn:10.0f} samples/s = {rn / cfg.sample_rate_hz:6.1f}x '
              'real time')
    print('overhead (node - core) / core, CPU time per round: '
          + ', '.join(f'{100 * o:.1f}%' for o in rounds_cpu))
    print(f'overhead: CPU time {100 * over_cpu:.1f}% (median of rounds {100 * med:.1f}%), '
          f'wall time {100 * over_wall:.1f}%   target <= 30%')
    node_rate = samples / cpu['node']
    ok = over_cpu <= 0.30 and node_rate / cfg.sample_rate_hz >= 100.0
    node.destroy_node()
    rclpy.try_shutdown()
    if sub is not None:
        time.sleep(0.5)
        sub.send_signal(signal.SIGINT)
        out, _ = sub.communicate(timeout=15)
        for line in out.splitlines():
            if line.startswith('received'):
                _, blocks, got_samples, gaps = line.split()
                print(f'subscriber (best effort, other process): received {blocks} of '
                      f'{published + 3} blocks, {gaps} gap(s) in the stamps')
    print('targets met' if ok else 'TARGET MISSED')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
