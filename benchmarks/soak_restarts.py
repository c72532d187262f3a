#!/usr/bin/env python3
# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Restart soak: the sim restarted every minute, the detector every 3 minutes (not a test).

Both nodes run as OS processes through the installed executables (as ``ros2 run``
starts them), at real time over DDS on loopback with the default QoS, in a DDS domain
reserved with a lock file. Each restart is a SIGINT and a new process. Each detector run
saves its own recording (``run<k>.rrd``): a restart with one ``rerun_path`` would
overwrite the previous run's file (issue 13, item 3).

The truth is what the sim published: this script subscribes to ``rotor_state`` (one
message per block, stamped like the block) and so knows every block of every sim run.
Checked and printed:

* no recording lost: one file per detector run, each passes ``rerun rrd verify``, and
  holds at least the windows (rows of ``/regime/stats/confidence``) that the run's last
  /diagnostics report before its SIGINT counted (a shutdown that lost the last seconds
  of series would fall short);
* no window lost beyond the outage: the recorded probe trace tells which blocks each
  detector run received; per stretch of consecutive blocks (one sim run seen by one
  detector run) the windows expected at the window hop are counted against the windows
  recorded there, consecutive windows must be one hop apart, and no published block may
  be missing inside a sim run (one missing before the first or after the last block a
  detector run got of a sim run, e.g. before DDS matched the new publisher, counts to
  that restart's outage);
* the outages themselves: stream time between the sim runs (restart) and between what
  consecutive detector runs received (restart), and blocks no detector received;
* every stop exits 0.

Run from the repository root after scripts/setup-venv::

    .venv/bin/python benchmarks/soak_restarts.py                 # 10 minutes
    .venv/bin/python benchmarks/soak_restarts.py --minutes 3 --sim-every 40 --detector-every 90

Exit status 0 when every check passes, 1 otherwise.
"""

from dataclasses import dataclass, field
from pathlib import Path
import signal
import sys
import time
from typing import Any, Dict, List, Optional, Tuple

from harness import (drop_workdir, soak_parser, soak_workdir,  # first: the sources
                     start_node, wait_drained)
import numpy as np
from rotor_monitor.demo import report_source
from rotor_monitor.demo.processes import child_env, DiagnosticsListener, NodeProcess
from rotor_monitor.demo.recording import series_stamps, verify_recording
from support.domains import reserve_domain_id  # noqa: I100

MACHINE = 'soak_restart_rotor'
# The sim's and the detector's defaults, set explicitly: the figures depend on them.
RATE_HZ, BLOCK = 10000.0, 2048
WINDOW, OVERLAP = 4096, 0.5
HOP = int(round(WINDOW * (1.0 - OVERLAP)))
#: Per-window series of the recording (one row per analysed window).
WINDOW_ENTITY = '/regime/stats/confidence'
#: The detector's rerun_trace_stride (its default, set explicitly).
TRACE_STRIDE = 5


@dataclass
class DetectorRun:
    """One detector process: its recording, and what it reported last."""

    index: int
    recording: Path
    proc: NodeProcess
    first_record: int  # listener records from here on are (also) this run's
    windows_reported: Optional[int] = None
    exit_code: Optional[int] = None
    stretches: List[Dict[str, float]] = field(default_factory=list)


def stretches_of(stamps_ns: np.ndarray, block_ns: int) -> List[Tuple[int, int]]:
    """
    Split block stamps into runs of consecutive blocks.

    Returns
    -------
    list of (int, int)
        Index ranges ``[i, j)`` of ``stamps_ns`` whose blocks follow each other without a
        gap (a stamp step within half a block of the block duration).

    """
    if not len(stamps_ns):
        return []
    breaks = np.flatnonzero(np.abs(np.diff(stamps_ns) - block_ns) > block_ns // 2) + 1
    edges = [0, *breaks.tolist(), len(stamps_ns)]
    return list(zip(edges[:-1], edges[1:]))


def expected_windows(samples: int) -> int:
    """Windows of WINDOW samples at the hop HOP in a stretch of `samples` samples."""
    return 0 if samples < WINDOW else (samples - WINDOW) // HOP + 1


def score_run(run: DetectorRun, published_ns: np.ndarray, stride: int = TRACE_STRIDE
              ) -> Dict[str, Any]:
    """
    Compare the windows of one detector run's recording with the blocks it received.

    The probe trace of the recording (every ``stride``-th sample of each block, from its
    first) tells which stretches of consecutive blocks the detector received: a gap of
    more than two trace steps is a missing block. The published stamps (``rotor_state``)
    count the blocks published while it ran that it did not receive; the listener may
    miss the first block of a new sim run (discovery), so they are not used to count the
    blocks of a stretch.
    """
    trace = series_stamps(run.recording, '/traces/probes')
    windows = series_stamps(run.recording, WINDOW_ENTITY)
    out: Dict[str, Any] = {'blocks': 0, 'windows': len(windows), 'expected': 0,
                           'bad_steps': 0, 'stretches': 0, 'missed': 0}
    if not len(trace):
        return out
    dt = 1.0 / RATE_HZ
    block_s = BLOCK * dt
    last_traced = ((BLOCK - 1) // stride) * stride  # index of a block's last traced sample
    breaks = np.flatnonzero(np.diff(trace) > 2.5 * stride * dt) + 1
    edges = [0, *breaks.tolist(), len(trace)]
    hop_s = HOP * dt
    for i, j in zip(edges[:-1], edges[1:]):
        first_s, last_s = trace[i], trace[j - 1]
        blocks = int(round((last_s - first_s - last_traced * dt) / block_s)) + 1
        end_s = first_s + blocks * block_s
        inside = windows[(windows >= first_s) & (windows < end_s)]
        expected = expected_windows(blocks * BLOCK)
        pub = published_ns[(published_ns >= (first_s - 1e-3) * 1e9)
                           & (published_ns < (end_s - 1e-3) * 1e9)]
        out['blocks'] += blocks
        out['expected'] += expected
        out['stretches'] += 1
        out['bad_steps'] += int(np.count_nonzero(np.abs(np.diff(inside) - hop_s) > 1e-4))
        run.stretches.append({'from_s': first_s, 'to_s': end_s, 'blocks': blocks,
                              'windows': len(inside), 'expected': expected,
                              'published': len(pub)})
    out['outside'] = out['windows'] - sum(s['windows'] for s in run.stretches)
    # Blocks published while it ran (between its first and last received) that it lacks:
    # those before the first or after the last received block of their sim run (its
    # publisher is not matched yet, or goes as it sends) belong to that restart's outage;
    # any other is a block lost inside a sim run.

    def received(t: float) -> bool:
        return any(st['from_s'] - 1e-3 <= t < st['to_s'] - 1e-3 for st in run.stretches)

    block_ns = int(round(block_s * 1e9))
    out['missed_at_restart'] = out['missed'] = 0
    for a, b in stretches_of(published_ns, block_ns):  # one sim run each
        got = [received(t) for t in published_ns[a:b] * 1e-9]
        if not any(got):
            continue
        first, last = got.index(True), len(got) - 1 - got[::-1].index(True)
        out['missed'] += got[first:last + 1].count(False)
        inside_run = (published_ns[a:b] * 1e-9 >= trace[0] - 1e-3) & \
            (published_ns[a:b] * 1e-9 < run.stretches[-1]['to_s'] - 1e-3)
        edge = [k for k in range(b - a) if inside_run[k] and not got[k]
                and not first <= k <= last]
        out['missed_at_restart'] += len(edge)
    return out


def main(argv: Optional[List[str]] = None) -> int:
    """Run the restart soak and print the figures; see the module docstring."""
    parser = soak_parser(__doc__)
    parser.add_argument('--sim-every', type=float, default=60.0,
                        help='seconds between sim restarts (default %(default)s)')
    parser.add_argument('--detector-every', type=float, default=180.0,
                        help='seconds between detector restarts (default %(default)s)')
    parser.add_argument('--detector-phase', type=float, default=90.0,
                        help='first detector restart [s], between two sim restarts')
    args = parser.parse_args(argv)

    work = soak_workdir('rotor_monitor_soak_restarts_')
    duration = 60.0 * args.minutes
    block_ns = int(round(BLOCK / RATE_HZ * 1e9))
    sim_params = {'machine_name': MACHINE, 'profile': 'constant', 'speed_rpm': args.speed_rpm,
                  'sample_rate_hz': RATE_HZ, 'block_size': BLOCK}
    sim_runs: List[NodeProcess] = []
    sim_codes: List[int] = []
    det_runs: List[DetectorRun] = []
    errors: List[str] = []

    with reserve_domain_id() as domain_id:
        env = child_env(domain_id)
        listener = DiagnosticsListener(domain_id, 'soak_restart_listener', ground_truth=False,
                                       block_stamps=True)

        def start_detector() -> DetectorRun:
            k = len(det_runs)
            rec = work / f'run{k}.rrd'
            proc = start_node('detector', {
                'machine_name': MACHINE, 'rerun_mode': 'save', 'rerun_path': str(rec),
                'window_length': WINDOW, 'window_overlap': OVERLAP,
                'rerun_trace_stride': TRACE_STRIDE}, env, work / f'detector{k}.log')
            run = DetectorRun(k, rec, proc, len(listener.snapshot()))
            det_runs.append(run)
            return run

        def start_sim() -> NodeProcess:
            proc = start_node('sim', sim_params, env, work / f'sim{len(sim_runs)}.log')
            sim_runs.append(proc)
            return proc

        def last_windows(run: DetectorRun, since: int) -> Optional[int]:
            counts = [int(r['values']['windows']) for r in listener.snapshot()[since:]
                      if r['hardware_id'] == MACHINE and report_source(r) == 'detector'
                      and 'windows' in r['values']]
            return counts[-1] if counts else None

        def stop_detector(run: DetectorRun) -> None:
            run.exit_code = run.proc.stop(signal.SIGINT, timeout=30.0)
            # Its last report before the SIGINT: the recording must hold at least these
            # windows (and those of its last diagnostics period).
            run.windows_reported = last_windows(run, run.first_record)

        try:
            det = start_detector()
            listener.wait_for(lambda r: r['hardware_id'] == MACHINE, 60.0)
            start_sim()
            t0 = time.monotonic()
            next_sim = t0 + args.sim_every
            next_det = t0 + args.detector_phase
            next_print = t0
            while (now := time.monotonic()) - t0 < duration:
                for proc in (sim_runs[-1], det.proc):
                    if not proc.running():
                        raise RuntimeError(f'{proc.argv[0]} exited early:\n'
                                           f'{proc.output()[-4000:]}')
                if now >= next_det:
                    # Let the detector analyse what it has: then stop it and start anew.
                    stop_detector(det)
                    print(f'soak: {now - t0:6.0f} s  detector run {det.index} stopped '
                          f'(exit {det.exit_code}, {det.windows_reported} windows); '
                          'restarting', flush=True)
                    det = start_detector()
                    next_det += args.detector_every
                if now >= next_sim:
                    code = sim_runs[-1].stop(signal.SIGINT, timeout=30.0)
                    sim_codes.append(code)
                    print(f'soak: {now - t0:6.0f} s  sim run {len(sim_runs) - 1} stopped '
                          f'(exit {code}); restarting', flush=True)
                    start_sim()
                    next_sim += args.sim_every
                if now >= next_print:
                    print(f'soak: {now - t0:6.0f} s  blocks seen '
                          f'{len(listener.block_stamps_ns())}', flush=True)
                    next_print = now + 60.0
                time.sleep(0.2)
        except (RuntimeError, LookupError) as exc:
            errors.append(str(exc))
        finally:
            if sim_runs and sim_runs[-1].running():
                sim_codes.append(sim_runs[-1].stop(signal.SIGINT, timeout=30.0))
            if det_runs and det_runs[-1].exit_code is None:
                run = det_runs[-1]
                # Drained: its STALE report comes after the last block it analysed.
                wait_drained(listener, MACHINE, len(listener.snapshot()))
                stop_detector(run)
            published = np.asarray(listener.block_stamps_ns(), dtype=np.int64)
            np.save(work / 'published_ns.npy', published)  # for a second look (--keep)
            listener.close()

    print(f'\nsoak_restarts: {args.minutes:g} min at real time, {args.speed_rpm:g} rpm, '
          f'DDS domain {domain_id}; sim restarted every {args.sim_every:g} s '
          f'({len(sim_runs)} runs), detector every {args.detector_every:g} s from '
          f'{args.detector_phase:g} s ({len(det_runs)} runs, each with its own rerun_path)')
    sim_stretches = stretches_of(published, block_ns)
    sim_gaps = [(published[i] - published[i - 1]) * 1e-9 - BLOCK / RATE_HZ
                for i, _ in sim_stretches[1:]]
    print(f'  sim: {len(published)} blocks seen published (rotor_state; the listener can '
          f'miss the first blocks of a new sim run) in {len(sim_stretches)} stretches; '
          f'outage at each restart {", ".join(f"{g:.1f}" for g in sim_gaps)} s of stream')
    checks = []
    total = {'blocks': 0, 'windows': 0, 'expected': 0, 'bad_steps': 0, 'missed': 0,
             'missed_at_restart': 0, 'outside': 0}
    missing_files = 0
    unverified = 0
    report_mismatch = 0
    received_ns: List[np.ndarray] = []
    for run in det_runs:
        if not run.recording.is_file():
            missing_files += 1
            print(f'  detector run {run.index}: NO RECORDING {run.recording}')
            continue
        ok, text = verify_recording(run.recording)
        unverified += not ok
        score = score_run(run, published)
        for key in total:
            total[key] += score[key]
        match = run.windows_reported is not None and score['windows'] >= run.windows_reported
        report_mismatch += not match
        print(f'  detector run {run.index}: exit {run.exit_code}, {run.recording.name} '
              f'{run.recording.stat().st_size / 2 ** 20:.1f} MiB verify '
              f"{'ok' if ok else 'FAILED'}; received {score['blocks']} blocks in "
              f"{score['stretches']} stretches; windows recorded {score['windows']}, "
              f"expected {score['expected']}, reported {run.windows_reported}, outside the "
              f"stretches {score['outside']}; steps not one hop {score['bad_steps']}; "
              f"published blocks missing in its stretches {score['missed']}")
        for s in run.stretches:
            print(f"      stretch {s['from_s'] - published[0] * 1e-9:8.1f} .. "
                  f"{s['to_s'] - published[0] * 1e-9:8.1f} s: {s['blocks']} blocks, "
                  f"{s['windows']} windows of {s['expected']} ({s['published']} blocks seen "
                  'published)')
        trace = series_stamps(run.recording, '/traces/probes')
        if len(trace):
            received_ns.append(np.array([trace[0], trace[-1]]))
    det_gaps = [received_ns[k + 1][0] - received_ns[k][1] for k in range(len(received_ns) - 1)]
    print(f'  detector restarts: stream time between consecutive runs '
          f'{", ".join(f"{g:.1f}" for g in det_gaps)} s; blocks received by the runs '
          f"{total['blocks']}; published while a run ran but not received: "
          f"{total['missed_at_restart']} at a sim restart (before its first or after its "
          f"last received block: part of the outage), {total['missed']} inside a sim run")
    lost = total['expected'] - total['windows']
    print(f"  windows: {total['windows']} recorded, {total['expected']} expected from the "
          f"blocks received ({lost} lost beyond the outages), {total['bad_steps']} steps "
          'that are not one hop')
    for error in errors:
        print(f'  error: {error}')
    checks.append(('no recording lost', missing_files == 0 and unverified == 0
                   and len(det_runs) > 0))
    checks.append(('each recording holds the windows its run reported', report_mismatch == 0))
    checks.append(('no window lost beyond the outages', lost == 0 and total['bad_steps'] == 0
                   and total['outside'] == 0 and total['missed'] == 0
                   and total['expected'] > 0))
    checks.append(('every stop exits 0', all(c == 0 for c in sim_codes)
                   and all(r.exit_code == 0 for r in det_runs) and not errors))
    for what, ok in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {what}")
    drop_workdir(work, args.keep)
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == '__main__':
    sys.exit(main())
