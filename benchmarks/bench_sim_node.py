#!/usr/bin/env python3
"""
Sustained sample throughput of the sim node with pacing off, against its core.

Three sides run in this process, on one CPU, in alternating chunks of the same number
of blocks, so that the load of the machine affects them alike:

* integrator: ``Simulator.advance(block_size, dt)`` with the parameters of the node;
* simcore: ``SimCore.next_block()``, the sim without ROS: integration, speed profile,
  probe model with noise, the stream rows and the ground truth of each block;
* node: ``SimNode.run_fast`` (the code path of ``rate_factor: 0``): the core, then the
  messages and publishing of probes, rotor_state, sim/ground_truth, /clock and
  (throttled) /diagnostics, serving the executor every 0.1 s.

By default a subscriber in a second process receives the probe stream (so DDS really
delivers it) and reports how many blocks it got.  The figures printed are the multiple
of real time of each side and the node's overhead ``(t_node − t_side) / t_side`` over
the sim core (what ROS adds: target ≤ 20 %, issue 10) and over the bare integrator
(formerly the measure, target ≤ 30 %, issue 3), and ≥ 100× real time.

    .venv/bin/python benchmarks/bench_sim_node.py [--rounds 5] [--blocks 40]
        [--block-size N] [--no-subscriber] [-p name:=value ...]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import time

from harness import start_helper  # first: it puts the sources on sys.path
from rotor_monitor.demo.processes import child_env
from support.domains import reserve_domain_id  # noqa: I100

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
            try:
                sub = start_helper(_SUBSCRIBER, env)
            except RuntimeError as exc:
                print(f'subscriber failed: {exc}', file=sys.stderr)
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


class SliceClock:
    """A monotonic clock that runs only between resume() and pause()."""

    def __init__(self) -> None:
        """Start paused at the current monotonic time."""
        self._t = time.monotonic()
        self._since = None

    def resume(self) -> None:
        """Let the clock run."""
        self._since = time.monotonic()

    def pause(self) -> None:
        """Stop the clock."""
        self._t = self()
        self._since = None

    def __call__(self) -> float:
        """Return the time [s]."""
        return self._t if self._since is None else self._t + time.monotonic() - self._since


def _run(args: argparse.Namespace, sub) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rotor_monitor.core.simulate import Simulator
    from rotor_monitor.sim.core import SimCore
    from rotor_monitor.sim.node import SimNode

    rclpy.init()
    overrides = [Parameter('rate_factor', value=0.0)] + _parse_overrides(args.params)
    if args.block_size:
        overrides.append(Parameter('block_size', value=args.block_size))
    node = SimNode(parameter_overrides=overrides)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    cfg = node.config
    integrator = Simulator(cfg.rotor_params(node.speed_rpm), start=cfg.initial_whirl)
    simcore = SimCore(cfg)
    n, dt = cfg.block_size, cfg.dt_tau
    if sub is not None:  # let discovery match the subscriber before timing
        deadline = time.monotonic() + 10.0
        while node.count_subscribers('probes') == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    # Warm-up: numba dispatch, first DDS writes; the three sides stay on the same orbit.
    node.run_fast(executor, max_blocks=3)
    for _ in range(3):
        integrator.advance(n, dt)
        simcore.next_block()

    def run_integrator(k: int) -> None:
        for _ in range(k):
            integrator.advance(n, dt)

    def run_simcore(k: int) -> None:
        for _ in range(k):
            simcore.next_block()

    published = [0]
    # The node's throttled work (/clock at most every 10 ms, /diagnostics every 0.1 s, an
    # executor pass every 0.1 s) is paced by the wall clock.  Here the node runs a third
    # of the time, which would triple that work per block against a node that runs
    # alone; its clock therefore stands still while the other sides run.
    node_clock = SliceClock()
    node.wall_clock = node_clock

    def run_node(k: int) -> None:
        node_clock.resume()
        published[0] += node.run_fast(executor, max_blocks=k)
        node_clock.pause()

    sides = {'integrator': run_integrator, 'simcore': run_simcore, 'node': run_node}
    # Alternate short chunks so that the sides see the same machine load; time them by
    # the CPU time of this process (all its threads, DDS included) and by the wall clock.
    chunk = max(1, min(args.chunk, args.blocks))
    cpu = dict.fromkeys(sides, 0.0)
    wall = dict.fromkeys(sides, 0.0)
    rounds = []
    for _ in range(args.rounds):
        rc = dict.fromkeys(sides, 0.0)
        done = 0
        while done < args.blocks:
            k = min(chunk, args.blocks - done)
            for side, run in sides.items():
                c0, w0 = time.process_time(), time.perf_counter()
                run(k)
                rc[side] += time.process_time() - c0
                wall[side] += time.perf_counter() - w0
            done += k
        for side in rc:
            cpu[side] += rc[side]
        rounds.append(rc)
    samples = args.rounds * args.blocks * n
    sim_s = samples / cfg.sample_rate_hz

    def over(t: dict, base: str) -> float:
        return (t['node'] - t[base]) / t[base]

    print(f'settings: {cfg.sample_rate_hz:g} Hz, block {n}, profile {cfg.profile} '
          f'{node.speed_rpm:g} rpm, mu {cfg.mu:g}, noise {cfg.noise_m_rms:g} m, '
          f'cpu {sorted(os.sched_getaffinity(0))}; {args.rounds} rounds x {args.blocks} '
          f'blocks per side, alternating in chunks of {chunk} ({sim_s:g} s simulated per '
          'side)')
    for label, t in (('CPU time', cpu), ('wall time', wall)):
        rates = ', '.join(f'{side} {samples / t[side] / cfg.sample_rate_hz:6.1f}x'
                          for side in sides)
        print(f'{label:9s}: real-time multiple: {rates}')
    per_block = {side: cpu[side] / (args.rounds * args.blocks) * 1e6 for side in sides}
    print('CPU per block: ' + ', '.join(f'{side} {us:.0f} us' for side, us in
                                        per_block.items()))
    for base, target in (('simcore', 0.20), ('integrator', None)):
        per_round = [over(rc, base) for rc in rounds]
        tgt = f'   target <= {100 * target:.0f}%' if target else ''
        print(f'node over {base}: CPU time {100 * over(cpu, base):.1f}% (median of rounds '
              f'{100 * statistics.median(per_round):.1f}%; rounds '
              + ', '.join(f'{100 * o:.1f}%' for o in per_round)
              + f'), wall time {100 * over(wall, base):.1f}%{tgt}')
    over_cpu = over(cpu, 'simcore')
    published = published[0]
    node_rate = samples / cpu['node']
    ok = over_cpu <= 0.20 and node_rate / cfg.sample_rate_hz >= 100.0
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
