#!/usr/bin/env python3
# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Soak test: sim and detector together for N minutes at 20x real time (not a unit test).

Both nodes run as OS processes through the installed executables, over DDS on loopback
at the default (sensor-data) QoS, in a DDS domain reserved with a lock file. The script
checks, and prints the figures of:

* dropped blocks: the detector's ``stamp_gap`` input faults (a missing block shows as a
  stamp jump), and the detector's analysed windows against what the sim's published
  blocks give at the window hop;
* memory: the resident set size of each process, sampled from /proc; growth after the
  first minute must stay under 10 % (``--rss-growth``);
* the recording: total size of the .rrd files (the detector rotates at
  ``rerun_max_file_mb`` and keeps ``rerun_max_files``), bounded by their product.

Run from the repository root after scripts/setup-venv::

    .venv/bin/python benchmarks/soak.py                 # 10 minutes, 20x
    .venv/bin/python benchmarks/soak.py --minutes 2     # a shorter check

Exit status 0 when every check passes, 1 otherwise.
"""

import math
from pathlib import Path
import signal
import sys
import time
from typing import Dict, List, Optional, Tuple

from harness import (drop_workdir, soak_parser, soak_workdir,  # first: the sources
                     start_node, wait_drained)
from rotor_monitor.demo import report_source, verify_recording
from rotor_monitor.demo.processes import child_env, DiagnosticsListener, NodeProcess
from support.domains import reserve_domain_id  # noqa: I100

MACHINE = 'soak_rotor'
# The detector's analysis windows (its defaults, set explicitly: the hop of the window count).
WINDOW, OVERLAP = 4096, 0.5
PAGE_KB = 1024


def rss_mib(pid: int) -> Optional[float]:
    """Return the resident set size of a process [MiB] from /proc, None if it is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / PAGE_KB
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def episodes(value: str) -> int:
    """Parse the episode count of a detector fault value ('3x: ...')."""
    head = value.split('x:', 1)[0]
    return int(head) if head.isdigit() else 1


def growth_after(samples: List[Tuple[float, float]],
                 t_from: float) -> Tuple[float, float, float]:
    """
    Memory growth after a point in time.

    Parameters
    ----------
    samples : list of (t_s, rss_mib)
        RSS samples in time order.
    t_from : float
        Start of the measured interval [s]: the baseline is the first sample from there.

    Returns
    -------
    (baseline, peak, growth) : (float, float, float)
        Baseline and largest RSS after ``t_from`` [MiB], and peak/baseline - 1.

    """
    later = [rss for t, rss in samples if t >= t_from]
    if not later:
        return math.nan, math.nan, math.nan
    base, peak = later[0], max(later)
    return base, peak, peak / base - 1.0


def main(argv: Optional[List[str]] = None) -> int:
    """Run the soak and print the figures; see the module docstring."""
    parser = soak_parser(__doc__)
    parser.add_argument('--rate-factor', type=float, default=20.0,
                        help='sim pacing, x real time (default %(default)s)')
    parser.add_argument('--max-file-mb', type=float, default=64.0,
                        help="detector's rerun_max_file_mb (default %(default)s)")
    parser.add_argument('--max-files', type=int, default=2,
                        help="detector's rerun_max_files (default %(default)s)")
    parser.add_argument('--rss-growth', type=float, default=0.10,
                        help='allowed RSS growth after the first minute (default 10%%)')
    parser.add_argument('--sample-every', type=float, default=5.0, help='seconds')
    args = parser.parse_args(argv)

    work = soak_workdir('rotor_monitor_soak_')
    recording = work / 'soak.rrd'
    duration = 60.0 * args.minutes
    warmup = min(60.0, duration / 3)
    rss: Dict[str, List[Tuple[float, float]]] = {'sim': [], 'detector': []}
    sizes: List[Tuple[float, float]] = []
    gaps = 0
    faults: Dict[str, int] = {}
    codes: Dict[str, int] = {}
    last_det: Dict[str, str] = {}
    last_sim: Dict[str, str] = {}
    seen = 0  # listener records already scanned
    with reserve_domain_id() as domain_id:
        env = child_env(domain_id)
        # /diagnostics only: the per-block ground truth would pile up in this process.
        listener = DiagnosticsListener(domain_id, 'soak_listener', ground_truth=False)
        procs: Dict[str, NodeProcess] = {}
        try:
            procs['detector'] = start_node('detector', {
                'machine_name': MACHINE, 'rerun_mode': 'save', 'rerun_path': str(recording),
                'rerun_max_file_mb': args.max_file_mb, 'rerun_max_files': args.max_files,
                'window_length': WINDOW, 'window_overlap': OVERLAP}, env,
                work / 'detector.log')
            listener.wait_for(lambda r: r['hardware_id'] == MACHINE, 30.0)
            procs['sim'] = start_node('sim', {
                'machine_name': MACHINE, 'profile': 'constant', 'speed_rpm': args.speed_rpm,
                'rate_factor': args.rate_factor}, env, work / 'sim.log')
            t0 = time.monotonic()
            next_print = t0
            while (now := time.monotonic()) - t0 < duration:
                for name, proc in procs.items():
                    if not proc.running():
                        raise RuntimeError(f'{name} exited early:\n{proc.output()[-4000:]}')
                    value = rss_mib(proc.pid)
                    if value is not None:
                        rss[name].append((now - t0, value))
                files = sorted(work.glob('soak*.rrd'))
                sizes.append((now - t0, sum(f.stat().st_size for f in files) / 2 ** 20))
                records = listener.snapshot()
                for rec in records[seen:]:
                    if rec['hardware_id'] != MACHINE or rec['topic'] != '/diagnostics':
                        continue
                    values = rec['values']
                    source = report_source(rec)
                    if source == 'sim':
                        last_sim = values
                    elif source == 'detector' and 'regime' in values:
                        last_det = values
                        for key, value in values.items():
                            if key.startswith('fault_'):
                                faults[key] = max(faults.get(key, 0), episodes(value))
                seen = len(records)
                gaps = faults.get('fault_stamp_gap', 0)
                if now >= next_print:
                    print(f'soak: {now - t0:6.0f} s  sim blocks {last_sim.get("blocks", "?"):>7}'
                          f'  achieved x{float(last_sim.get("achieved_rate_factor", "nan")):5.1f}'
                          f'  detector windows {last_det.get("windows", "?"):>6}'
                          f'  regime {last_det.get("regime", "?"):<14} gaps {gaps}'
                          f'  RSS sim {rss["sim"][-1][1] if rss["sim"] else math.nan:6.1f}'
                          f' / det {rss["detector"][-1][1] if rss["detector"] else math.nan:6.1f}'
                          f' MiB  rrd {sizes[-1][1]:7.1f} MiB', flush=True)
                    next_print = now + 60.0
                time.sleep(args.sample_every)
        except (RuntimeError, LookupError) as exc:
            print(f'soak: {exc}', file=sys.stderr)
            codes['error'] = 1
        finally:
            mark = len(listener.snapshot())
            if 'sim' in procs:
                codes['sim'] = procs['sim'].stop(signal.SIGINT, timeout=30.0)
            if 'detector' in procs:
                # Let the detector drain its queue: its STALE report comes after the last
                # block it analysed, and carries the final window count.
                final = wait_drained(listener, MACHINE, mark, analysed=True)
                for rec in listener.snapshot()[seen:]:
                    if rec['hardware_id'] == MACHINE and report_source(rec) == 'sim':
                        last_sim = rec['values']  # its last count before the SIGINT
                if final is not None:
                    last_det = final['values']
                codes['detector'] = procs['detector'].stop(signal.SIGINT, timeout=30.0)
            listener.close()

    files = sorted(work.glob('soak*.rrd'))
    verified = all(verify_recording(f)[0] for f in files) if files else False
    cap = args.max_file_mb * args.max_files
    peak_size = max((s for _, s in sizes), default=0.0)
    sim_blocks = int(last_sim.get('blocks', 0) or 0)
    block_size = int(last_sim.get('block_size', 1024) or 1024)
    windows = int(last_det.get('windows', 0) or 0)
    expected_windows = (sim_blocks * block_size - WINDOW) / (WINDOW * (1.0 - OVERLAP)) + 1
    checks = []
    print(f'\nsoak: {args.minutes:g} min at x{args.rate_factor:g} real time, '
          f'{args.speed_rpm:g} rpm, DDS domain {domain_id}, default QoS')
    print(f'  sim: published {sim_blocks} blocks of {block_size} samples, achieved x'
          f'{float(last_sim.get("achieved_rate_factor", "nan")):.1f}, lag events '
          f'{last_sim.get("lag_events", "?")}')
    ratio = windows / expected_windows if expected_windows else math.nan
    print(f'  detector: {windows} windows analysed, {expected_windows:.0f} expected from the '
          f'published blocks (ratio {ratio:.3f}); stamp gaps (dropped blocks) {gaps}; '
          f'other input faults {({k: v for k, v in faults.items() if k != "fault_stamp_gap"})}')
    # A lost block is a stamp gap for the detector, which also resets its window there.
    checks.append(('no dropped blocks', gaps == 0 and ratio >= 0.995))
    for name in ('sim', 'detector'):
        base, peak, growth = growth_after(rss[name], warmup)
        print(f'  RSS {name}: {base:.1f} MiB after {warmup:.0f} s, peak {peak:.1f} MiB, '
              f'growth {100 * growth:+.1f}% (limit {100 * args.rss_growth:.0f}%)')
        checks.append((f'{name} RSS bounded', growth < args.rss_growth))
    print(f'  recording: {len(files)} file(s), peak total {peak_size:.1f} MiB, cap '
          f'{cap:.0f} MiB (rerun_max_file_mb x rerun_max_files), rerun rrd verify '
          f"{'ok' if verified else 'FAILED'}")
    checks.append(('recording bounded', peak_size <= cap * 1.05))
    checks.append(('recording verifies', verified))
    checks.append(('both exit 0 on SIGINT', codes.get('sim') == 0 and codes.get('detector') == 0
                   and not codes.get('error')))
    for what, ok in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {what}")
    drop_workdir(work, args.keep)
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == '__main__':
    sys.exit(main())
