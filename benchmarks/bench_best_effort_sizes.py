#!/usr/bin/env python3
"""
Which probe-block sizes best-effort QoS delivers between two processes on this machine.

A subscriber process (best effort, keep last 50, as the detector's default) counts the
``probes`` blocks it receives; this process publishes ``--count`` blocks of each size
with the sim's default best-effort publisher (keep last 5), ``--period`` s apart (the
sim's real-time block period is 0.2 s), and prints received / sent per size. The result
is the limit the sim enforces for best-effort blocks (``BEST_EFFORT_MAX_BLOCK_BYTES`` in
rotor_monitor/sim/params.py, docs/sim.md); re-measure it with this script on another
machine or DDS configuration.

    .venv/bin/python benchmarks/bench_best_effort_sizes.py [--count 20] [--period 0.2]
        [--sizes 2048,4096,8192,16384,32768,65536] [--reliable]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

from harness import start_helper  # first: it puts the sources on sys.path
from rotor_monitor.demo.processes import child_env
from support.domains import reserve_domain_id  # noqa: I100

_SUBSCRIBER = r"""
import sys
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rotor_monitor.interface.messages import PointCloud2
rclpy.init()
node = rclpy.create_node('bench_best_effort_listener')
got = {}
def on_block(msg):
    got[msg.width] = got.get(msg.width, 0) + 1
rel = ReliabilityPolicy.RELIABLE if sys.argv[1] == '1' else ReliabilityPolicy.BEST_EFFORT
node.create_subscription(PointCloud2, 'probes', on_block, QoSProfile(depth=50, reliability=rel))
print('ready', flush=True)
for line in sys.stdin:
    if line.strip() == 'report':
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
        print(' '.join(f'{k}:{v}' for k, v in sorted(got.items())), flush=True)
        got.clear()
    else:
        end = float(line)
        import time
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
"""


def main() -> int:
    """Measure and print the delivery of each block size."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=20)
    parser.add_argument('--period', type=float, default=0.2)
    parser.add_argument('--sizes', default='1024,2048,4096,8192,12288,16384,32768,65536')
    parser.add_argument('--reliable', action='store_true')
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(',')]

    import numpy as np
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from rotor_monitor.interface.messages import encode_block, PointCloud2

    with reserve_domain_id() as domain_id:
        env = child_env(domain_id)
        sub = start_helper(_SUBSCRIBER, env, '1' if args.reliable else '0',
                           stdin=subprocess.PIPE)
        rclpy.init(domain_id=domain_id)
        node = rclpy.create_node('bench_best_effort_talker')
        rel = ReliabilityPolicy.RELIABLE if args.reliable else ReliabilityPolicy.BEST_EFFORT
        pub = node.create_publisher(PointCloud2, 'probes', QoSProfile(depth=5, reliability=rel))
        try:
            deadline = time.monotonic() + 30
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            print(f'{"samples":>8} {"bytes":>9} {"received":>9}  '
                  f'({"reliable" if args.reliable else "best effort"}, '
                  f'{args.count} blocks {args.period:g} s apart)')
            for n in sizes:
                t = np.arange(n) * 1e-4
                msg = encode_block(0, t, np.zeros(n), np.zeros(n), np.zeros(n))
                span = args.count * args.period + 1.0
                sub.stdin.write(f'{time.monotonic() + span}\n')
                sub.stdin.flush()
                time.sleep(0.2)
                for k in range(args.count):
                    msg.header.stamp.sec = k
                    pub.publish(msg)
                    time.sleep(args.period)
                time.sleep(1.0)
                sub.stdin.write('report\n')
                sub.stdin.flush()
                counts = dict(kv.split(':') for kv in sub.stdout.readline().split())
                got = int(counts.get(str(n), 0))
                print(f'{n:>8} {32 * n:>9} {got:>4} / {args.count}', flush=True)
        finally:
            sub.kill()
            sub.wait(10)
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
