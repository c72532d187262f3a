#!/usr/bin/env python3
"""
Speed and memory of ``rotor-monitor analyze`` on a 10-minute recording.

Input: ``rotor-monitor record-sim`` of the sim at its defaults (the paper's Fig. 6
machine, stick-slip at 2400 rpm, 10 kHz in blocks of 2048, 1 µm noise) for 10 minutes,
the topics ``/probes`` and ``/rotor_state`` (what ``ros2 bag record -s mcap /probes
/rotor_state`` keeps of a real machine), rosbag2's default MCAP layout (uncompressed
chunks of 768 KiB); and the same with the sim's ground truth and /diagnostics.

Measured side by side, in interleaved rounds (the 2 cores are shared):

* ``analyze`` as a user runs it (the installed console script's code, a child process),
  with the Rerun recording (default) and with ``--no-rerun``: wall and CPU time (all
  threads) over the recorded time, and the child's peak resident memory;
* the floor: the same detector core fed the sim's messages from memory (no bag, no
  decoding, Rerun off), in this process: CPU time over the recorded time;
* peak memory on a 2-minute bag of the same stream: a streamed reader needs the same
  memory for 2 and for 10 minutes.

Target (issue 15): analyze ≤ 1/100 of the recorded time, bounded memory.

Run from the repository root:  .venv/bin/python benchmarks/bench_analyze.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Dict, List

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from rotor_monitor.bag.analyze import BagAnalysis  # noqa: E402
from rotor_monitor.bag.reader import BagMessage  # noqa: E402
from rotor_monitor.bag.sim_recording import record_sim, SimBlocks  # noqa: E402
from rotor_monitor.detector.params import DetectorConfig  # noqa: E402
from rotor_monitor.sim.params import SimConfig  # noqa: E402

# The child reports its own peak resident memory (VmHWM) when it exits.  A forked child
# inherits the parent's peak in getrusage's ru_maxrss, so it resets VmHWM first
# (Linux: `5` to /proc/self/clear_refs).
RUN = ('import atexit, re, sys\n'
       'open("/proc/self/clear_refs", "w").write("5")\n'
       'def peak():\n'
       '    text = open("/proc/self/status").read()\n'
       '    sys.stderr.write("maxrss_kib %s\\n" % re.search(r"VmHWM:\\s+(\\d+)", text)[1])\n'
       'atexit.register(peak)\n'
       'from rotor_monitor.core.cli import main\n'
       'sys.exit(main(sys.argv[1:]))')


def run_analyze(bag: Path, out: Path, *args: str) -> Dict[str, float]:
    """
    Run analyze in a child process.

    Returns wall time of the process and of the analysis (its own figure: reading the bag
    to the last output, without the interpreter's start-up), CPU time [s], peak RSS [MiB].
    """
    for p in (out.with_suffix('.csv'), out.with_suffix('.rrd')):
        if p.exists():
            p.unlink()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, '-c', RUN, 'analyze', str(bag), '--json', '-o',
                           str(out.with_suffix('.csv')), '--rerun', str(out.with_suffix('.rrd')),
                           *args], env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f'analyze failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}')
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    rss = [int(line.split()[1]) for line in proc.stderr.splitlines()
           if line.startswith('maxrss_kib ')]
    summary = json.loads(proc.stdout)
    return {'wall': wall, 'cpu': cpu, 'rss_mib': rss[-1] / 1024.0,
            'analysis': summary['elapsed_s'], 'analysis_cpu': summary['cpu_s'],
            'windows': summary['windows'],
            'faults': len(summary['faults'])}


def floor_cpu(cfg: SimConfig, seconds: float) -> float:
    """CPU time (all threads) of the detector core fed the sim's messages from memory."""
    src = SimBlocks(cfg)
    msgs: List[BagMessage] = []
    for block in src.blocks(seconds):
        sent = src.stamp_ns(src.sample_index)
        for topic, msg in block.messages[:2]:
            msgs.append(BagMessage(topic, 0, sent, sent, msg, None, 0))
    rows: list = []
    analysis = BagAnalysis(DetectorConfig(rerun_mode='off'), rows.append)
    c0 = time.process_time()
    for m in msgs:
        analysis.feed(m)
    analysis.close()   # as analyze: the friction estimator's last windows and columns in
    return time.process_time() - c0


def main() -> int:
    """Record the bags, run the rounds, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--rounds', type=int, default=3)
    args = parser.parse_args()
    seconds = 60.0 * args.minutes
    cfg = SimConfig()
    with tempfile.TemporaryDirectory(prefix='bench_analyze_') as tmp:
        tmp_path = Path(tmp)
        t0 = time.perf_counter()
        bag = tmp_path / 'probes'
        record_sim(cfg, str(bag), seconds, topics=['/probes', '/rotor_state'])
        full = tmp_path / 'all_topics'
        record_sim(cfg, str(full), seconds)
        short = tmp_path / 'short'
        record_sim(cfg, str(short), seconds / 5, topics=['/probes', '/rotor_state'])
        size = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
        print(f'recorded {seconds:.0f} s of /probes + /rotor_state ({size:.0f} MiB) and of '
              f'all sim topics in {time.perf_counter() - t0:.1f} s')
        # Warm numba's cache and the imports once (not measured).
        run_analyze(short, tmp_path / 'warm', '--no-rerun')
        results: Dict[str, List[Dict[str, float]]] = {'short': [], 'norerun': [],
                                                      'rerun': [], 'all': [], 'floor': []}
        for _ in range(args.rounds):
            results['short'].append(run_analyze(short, tmp_path / 's', '--no-rerun'))
            results['floor'].append({'cpu': floor_cpu(cfg, seconds)})
            results['norerun'].append(run_analyze(bag, tmp_path / 'n', '--no-rerun'))
            results['all'].append(run_analyze(full, tmp_path / 'a', '--no-rerun'))
            results['rerun'].append(run_analyze(bag, tmp_path / 'r'))
        last = results['rerun'][-1]
        print(f"{last['windows']} windows, {last['faults']} fault kinds")

    def med(key: str, field: str) -> float:
        return statistics.median(r[field] for r in results[key])

    rec = seconds
    print(f'\nanalyze of {args.minutes:g} min at 10 kHz (median of {args.rounds} rounds; '
          'ratio = time / recorded time, target <= 1/100):')
    print('(process: the whole command, with the interpreter start-up, imports and numba '
          'cache loads; analysis: from the first message to the closed outputs)')
    print(f'{"":46} {"process":>8} {"ratio":>7} {"CPU":>7} {"ratio":>7} {"analysis":>9} '
          f'{"ratio":>7} {"CPU":>7} {"ratio":>7}')
    for key, label in (('rerun', 'analyze (Rerun recording, the default)'),
                       ('norerun', 'analyze --no-rerun'),
                       ('all', 'analyze --no-rerun, bag + truth, /diagnostics')):
        w, c = med(key, 'wall'), med(key, 'cpu')
        a, ac = med(key, 'analysis'), med(key, 'analysis_cpu')
        print(f'{label:46} {w:7.2f}s 1/{rec / w:<5.0f} {c:6.2f}s 1/{rec / c:<5.0f} '
              f'{a:8.2f}s 1/{rec / a:<5.0f} {ac:6.2f}s 1/{rec / ac:<5.0f}')
    print('the default command per round: ' + ', '.join(
        f"CPU 1/{rec / r['cpu']:.0f} (wall 1/{rec / r['wall']:.0f})" for r in results['rerun']))
    fc = med('floor', 'cpu')
    print(f'{"floor: detector core, messages in memory":46} {"":>8} {"":>7} {"":>7} {"":>7} '
          f'{"":>9} {"":>7} {fc:6.2f}s 1/{rec / fc:<5.0f}')
    print(f'reading and decoding the bag: +{100 * (med("norerun", "analysis_cpu") / fc - 1):.0f} '
          '% CPU over the floor (analysis of analyze --no-rerun vs floor)')
    print(f'peak RSS of analyze --no-rerun: {med("short", "rss_mib"):.0f} MiB for '
          f'{seconds / 5:.0f} s, {med("norerun", "rss_mib"):.0f} MiB for {seconds:.0f} s '
          f'({size:.0f} MiB bag); with Rerun: {med("rerun", "rss_mib"):.0f} MiB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
