"""
The arguments of ``rotor-monitor record-sim`` and ``analyze``, without their heavy imports.

``rotor-monitor --help`` builds every verb's parser; the MCAP, ROS-message and analysis
imports of :mod:`rotor_monitor.bag.cli` wait until one of these verbs runs.
"""

from __future__ import annotations

from typing import Any, Callable

#: Topics of a recording that ``analyze`` reads by default (the nodes' names).
PROBES_TOPIC, ROTOR_STATE_TOPIC, TRUTH_TOPIC = '/probes', '/rotor_state', '/sim/ground_truth'
#: Chunk compressions of the MCAP writer (rosbag2's names).
COMPRESSION_NAMES = ('none', 'zstd', 'lz4')


def _command(name: str) -> Callable[[Any], int]:
    """Return a verb's function that imports :mod:`rotor_monitor.bag.cli` when called."""
    def run(args: Any) -> int:
        from rotor_monitor.bag import cli
        return getattr(cli, name)(args)
    return run


def add_commands(sub: Any) -> None:
    """Register ``record-sim`` and ``analyze`` on the subparsers of ``rotor-monitor``."""
    p = sub.add_parser('record-sim', help="write a rosbag2 (MCAP) recording of the sim's "
                       'topics, from the exact core')
    p.add_argument('output', help='bag directory to create (must not exist)')
    p.add_argument('--duration', type=float, default=60.0,
                   help='seconds of signal (%(default)s)')
    p.add_argument('-p', '--param', action='append', default=[], metavar='NAME=VALUE',
                   help='a sim parameter (docs/sim.md), e.g. -p mu=0.3 -p profile=ramp')
    p.add_argument('--start-ns', type=int, default=None,
                   help='stamp of the first sample [ns since the epoch] (default: now)')
    p.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                   help="record only these of the sim's topics (default: all), as "
                        '`ros2 bag record TOPIC...`')
    p.add_argument('--compression', choices=sorted(COMPRESSION_NAMES), default='none',
                   help="chunk compression (%(default)s, rosbag2's default)")
    p.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    p.add_argument('--json', action='store_true', help='print a JSON summary')
    p.set_defaults(func=_command('cmd_record_sim'))

    p = sub.add_parser('analyze', help="run the detector's analysis on a rosbag2 (MCAP) "
                       'recording: per-window report, Rerun recording, regime summary')
    p.add_argument('bag', help='a rosbag2 directory (metadata.yaml) or one .mcap file')
    p.add_argument('-o', '--output', default=None,
                   help='per-window report, .csv or .parquet (default: <bag>_windows.csv)')
    p.add_argument('--rerun', default=None, help='Rerun recording to write (default: '
                   '<bag>.rrd)')
    p.add_argument('--no-rerun', action='store_true', help='write no Rerun recording')
    p.add_argument('--probes-topic', default=PROBES_TOPIC, help='(%(default)s)')
    p.add_argument('--rotor-state-topic', default=ROTOR_STATE_TOPIC, help='(%(default)s)')
    p.add_argument('--truth-topic', default=TRUTH_TOPIC,
                   help="the sim's ground truth, if recorded (%(default)s)")
    p.add_argument('-p', '--param', action='append', default=[], metavar='NAME=VALUE',
                   help='a detector parameter (docs/detector.md), e.g. -p mu=0.3')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress bar, no log')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=_command('cmd_analyze'))
