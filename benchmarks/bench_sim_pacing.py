#!/usr/bin/env python3
"""
Achieved pacing of the sim node on the real wall clock: simulated time / wall time.

The sim node runs in this process at ``rate_factor`` R for ``--seconds`` of wall time,
spun by an executor as ``ros2 run`` spins it; the figures printed are the blocks
published, the achieved factor (simulated seconds per wall second) and its ratio to R,
and the lag events. This is the timed part of the old
``test_sim_node.py::test_paced_faster_than_real_time`` (a wall-clock throughput assert
fails on a loaded machine); the test now checks the pacing logic on a hand-moved clock.

    .venv/bin/python benchmarks/bench_sim_pacing.py [--rate-factor 4] [--seconds 3]
        [--block-size 200]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

REPO = Path(__file__).resolve().parents[1]
for _path in (REPO, REPO / 'test'):  # the sources, and the tests' helpers
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from support.domains import reserve_domain_id  # noqa: E402


def main() -> int:
    """Run the node paced and print what it achieved."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate-factor', type=float, default=4.0)
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--block-size', type=int, default=200)
    args = parser.parse_args()
    with reserve_domain_id() as domain_id:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        from rotor_monitor.sim.node import SimNode

        rclpy.init()
        params = {'rate_factor': args.rate_factor, 'block_size': args.block_size}
        node = SimNode('bench_sim', parameter_overrides=[Parameter(k, value=v)
                                                         for k, v in params.items()])
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            t0 = time.monotonic()
            n0 = node.sample_index
            while time.monotonic() - t0 < args.seconds:
                executor.spin_once(timeout_sec=0.05)
            wall = time.monotonic() - t0
            sim_s = (node.sample_index - n0) / node.config.sample_rate_hz
            achieved = sim_s / wall
            print(f'rate_factor {args.rate_factor:g}, blocks of {args.block_size}: '
                  f'{(node.sample_index - n0) // args.block_size} blocks in {wall:.2f} s, '
                  f'achieved {achieved:.3f}x ({achieved / args.rate_factor:.3f} of the '
                  f'target), lag events {node.core.lag_events}')
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
