"""
``rotor-monitor record-sim OUT`` and ``rotor-monitor analyze BAG``.

``record-sim`` writes what ``ros2 bag record -s mcap`` records of the sim's topics, from
the exact core (``-p name=value`` takes the sim's parameters, as ``ros2 run rotor_monitor
sim --ros-args -p name:=value``).  ``analyze`` runs the detector's analysis on a bag
(``-p name=value``: the detector's parameters) and writes the per-window report, a Rerun
recording with the live detector's blueprint and a summary of the regime segments.
Neither ever overwrites an existing file or directory (exit status 2).
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import asdict, fields
import gc
import json
import math
from pathlib import Path
import re
import signal
import sys
import threading
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence

from rotor_monitor.bag.analyze import BagAnalysis, LogLine
from rotor_monitor.bag.project import (agreement, DETECTOR_PARAMS, DetectorConfig,
                                       format_segments, regime_segments, SIM_PARAMS,
                                       SimConfig)
from rotor_monitor.bag.reader import BagError, MessageStream, open_bag
from rotor_monitor.bag.report_row import COLUMN_TYPES, COLUMNS, row_values, WindowRow
from rotor_monitor.bag.sim_recording import record_sim, select_topics
from rotor_monitor.bag.writer import BagExistsError
from rotor_monitor.core.cli_outputs import check_writable, refuse_existing, UsageError
from rotor_monitor.core.machine import Machine

#: How a -p value that cannot be read is described (bool: true or false).
_KIND_TEXT = {int: 'an integer', float: 'a number', str: 'a string', bool: 'true or false'}
#: A ROS parameter assignment in a hint: ``name:=value``.
_ROS_ASSIGN = re.compile(r'\b(\w+):=(\S+)')
#: Sim parameters that make no sense for a recording (it is stamped as a real-time run).
_NOT_FOR_RECORDING = ('rate_factor', 'duration_s')
#: Detector parameters that ``analyze`` sets from its own options.
_SET_BY_ANALYZE = ('rerun_mode', 'rerun_path')
#: Parameters that describe the machine: they must match the recorded one.
MACHINE_KEYS = tuple(f.name for f in fields(Machine) if f.name != 'machine_name') + (
    'sample_rate_hz',)


def parse_params(items: Sequence[str], specs: Mapping[str, Any]) -> Dict[str, Any]:
    """
    Turn ``name=value`` items into typed parameter values (the type of each default).

    Raises
    ------
    UsageError
        Naming ``-p`` and the item for an unknown name or an unreadable value.

    """
    out: Dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition('=')
        name = name.strip()
        if not sep:
            raise UsageError(f'-p: expected NAME=VALUE, got {item!r}')
        spec = specs.get(name)
        if spec is None:
            raise UsageError(f'-p {name}: unknown parameter (see the docs for the list)')
        kind = type(spec.default)
        try:
            if kind is bool:
                if text.lower() not in ('true', 'false'):
                    raise ValueError
                value: Any = text.lower() == 'true'
            else:
                value = kind(text)
        except ValueError:
            raise UsageError(f'-p {name}: {text!r} is not {_KIND_TEXT.get(kind, kind.__name__)}'
                             ) from None
        out[name] = value
    return out


def _config(cls: Any, values: Dict[str, Any]) -> Any:
    try:
        return cls.from_mapping(values)
    except ValueError as exc:  # ConfigError names the parameter
        # The configs' hints are written for the nodes (``reliable:=true``, ROS syntax);
        # here they are given as this command line takes them.
        raise UsageError('-p ' + _ROS_ASSIGN.sub(r'-p \1=\2', str(exc))) from None


def _progress(total: Optional[float], enabled: bool, unit: str) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False,
                bar_format='{l_bar}{bar}| {n:.0f}/{total:.0f} {unit} [{elapsed}<{remaining}]'
                if total else None)


def _interactive(args: argparse.Namespace) -> bool:
    return not args.json and not args.quiet and sys.stderr.isatty()


# ------------------------------------------------------------------------- record-sim

class _StopAtBlock:
    """
    SIGINT and SIGTERM stop the recording at the next block boundary.

    SIGTERM's default ends the process at once and leaves the bag without metadata.yaml;
    a KeyboardInterrupt raised wherever the signal lands can cut the MCAP writer in the
    middle of flushing a chunk (its messages are lost while metadata.yaml counts them).
    So a signal only sets a flag, :meth:`check` (called after each written block) raises
    KeyboardInterrupt and the writer's ``with`` closes the bag as after Ctrl-C.  A second
    signal interrupts at once.  Nothing is installed outside the main thread.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested = False
        self._previous: Dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def check(self) -> None:
        """Raise KeyboardInterrupt if a signal came since the last check."""
        if self.requested:
            raise KeyboardInterrupt

    def __enter__(self) -> '_StopAtBlock':
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)


def cmd_record_sim(args: argparse.Namespace) -> int:
    """Write a bag of the sim's topics."""
    values = parse_params(args.param, SIM_PARAMS)
    bad = [n for n in values if n in _NOT_FOR_RECORDING]
    if bad:
        raise UsageError(f'-p {bad[0]}: not used by record-sim (the recording is stamped as '
                         'a real-time run; its length is --duration)')
    cfg = _config(SimConfig, values)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f'--duration: must be a number of seconds > 0, got {args.duration!r}')
    try:
        select_topics(cfg, args.topics)
    except ValueError as exc:
        raise UsageError(f'--topics: {exc}') from None
    out = Path(args.output)
    refuse_existing(out, 'output')
    # The bag directory is created, its parent never (a typo would scatter folders).
    check_writable('output', str(out))
    epoch = time.time_ns() if args.start_ns is None else args.start_ns
    if epoch < 0:
        raise UsageError(f'--start-ns: must be >= 0, got {epoch}')
    bar = _progress(args.duration, _interactive(args), 's')
    t0 = time.perf_counter()

    stop = _StopAtBlock()

    def step(block: Any) -> None:
        if bar is not None:
            bar.update(cfg.block_period_s)
        stop.check()

    try:
        with stop:
            bag = record_sim(cfg, str(out), args.duration, epoch, args.compression, step,
                             topics=args.topics)
    except BagExistsError as exc:
        raise UsageError(str(exc)) from None
    except (RuntimeError, ValueError) as exc:  # the integrator failed; the bag is closed
        sys.stderr.write(f'rotor-monitor record-sim: simulation stopped: {exc}; the bag '
                         f'{out} holds what was simulated before\n')
        return 1
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    meta = bag.metadata()
    d = {'output': str(out), 'file': str(out / bag.file_name), 'messages': bag.message_count,
         'duration_s': meta['duration']['nanoseconds'] * 1e-9, 'elapsed_s': elapsed,
         'topics': {t['topic_metadata']['name']: t['message_count']
                    for t in meta['topics_with_message_count']}}
    if args.json:
        print(json.dumps(d, allow_nan=False))
    else:
        print(f"wrote {bag.message_count} messages ({args.duration:g} s of the sim's topics: "
              + ', '.join(f'{k} {v}' for k, v in d['topics'].items())
              + f') to {out} in {elapsed:.1f} s')
    return 0


# ---------------------------------------------------------------------------- analyze

class ReportFile:
    """The per-window report, written row by row: CSV, or Parquet for ``.parquet``."""

    BATCH = 1024

    def __init__(self, path: Path) -> None:
        """Open the file."""
        self.path = path
        self.parquet = path.suffix.lower() == '.parquet'
        self._rows: List[Dict[str, Any]] = []
        self._writer: Any = None
        if self.parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq
            self._pa = pa
            types = {'float': pa.float64(), 'str': pa.string(), 'int': pa.int64(),
                     'bool': pa.bool_()}
            self._schema = pa.schema([(f, types[COLUMN_TYPES[f]]) for f in COLUMNS])
            self._writer = pq.ParquetWriter(str(path), self._schema)
        else:
            self._fh = open(path, 'w', newline='', encoding='utf-8')
            self._csv = csv.writer(self._fh)
            self._csv.writerow(COLUMNS)

    def add(self, row: WindowRow) -> None:
        """Append a row."""
        if not self.parquet:
            # csv writes floats with repr (full precision), None as an empty field.
            self._csv.writerow(row_values(row))
            return
        self._rows.append(dict(zip(COLUMNS, row_values(row))))
        if len(self._rows) >= self.BATCH:
            self._flush()

    def _flush(self) -> None:
        if self._rows:
            self._writer.write_table(self._pa.Table.from_pylist(self._rows, self._schema))
            self._rows = []

    def close(self) -> None:
        """Write what is pending and close."""
        if self.parquet:
            self._flush()
            self._writer.close()
        else:
            self._fh.close()


def _default_output(bag: Path, suffix: str) -> Path:
    name = bag.name[:-len('.mcap')] if bag.name.endswith('.mcap') else bag.name
    return Path(f'{name}{suffix}')


def _machine_mismatch(metadata: Mapping[str, Any], cfg: DetectorConfig) -> List[str]:
    """Machine parameters of a recorded sim (custom_data) that differ from the detector's."""
    data = metadata.get('custom_data') or {}
    out = []
    for key in MACHINE_KEYS:
        text = data.get(f'sim.{key}')
        if text is None:
            continue
        try:
            recorded = float(text)
        except ValueError:
            continue
        if not math.isclose(recorded, float(getattr(cfg, key)), rel_tol=1e-9):
            out.append(f'{key}={text}')
    return out


def _json_values(values: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the values with JSON's null for NaN and inf (strict JSON has neither)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in values.items()}


def _segments_json(reports: Sequence[Any]) -> List[Dict[str, Any]]:
    return [_json_values(asdict(s)) for s in regime_segments(reports)]


def cmd_analyze(args: argparse.Namespace) -> int:
    """Analyse a bag as the detector does and report per window."""
    values = parse_params(args.param, DETECTOR_PARAMS)
    bad = [n for n in values if n in _SET_BY_ANALYZE]
    if bad:
        raise UsageError(f'-p {bad[0]}: set by analyze (use --rerun PATH or --no-rerun)')
    try:
        info = open_bag(args.bag)
    except BagError as exc:
        raise UsageError(str(exc)) from None
    report_path = Path(args.output or _default_output(info.path, '_windows.csv'))
    if report_path.suffix.lower() not in ('.csv', '.parquet'):
        raise UsageError(f'--output: must end in .csv or .parquet, got {str(report_path)!r}')
    rerun_path = None if args.no_rerun else (
        Path(args.rerun) if args.rerun else _default_output(info.path, '.rrd'))
    values.update(rerun_mode='off' if rerun_path is None else 'save',
                  rerun_path=str(rerun_path or ''))
    cfg = _config(DetectorConfig, values)
    refuse_existing(report_path, 'report')
    if rerun_path is not None:
        refuse_existing(rerun_path, 'recording')
    mismatch = _machine_mismatch(info.metadata, cfg)
    if mismatch:
        info.warnings.append('the bag was recorded from a sim with ' + ', '.join(mismatch)
                             + ' but the detector is configured otherwise; pass '
                             + ' '.join(f'-p {m}' for m in mismatch) + ' to match')

    interactive = _interactive(args)
    total = None if info.start_ns is None else (info.end_ns - info.start_ns) * 1e-9
    bar = _progress(total, interactive, 's')

    def log(line: LogLine) -> None:
        if args.json or args.quiet:
            return
        text = f'[{line.level}] [{line.t_s:9.3f} s] detector: {line.text}'
        if bar is not None:
            bar.write(text, file=sys.stderr)
        else:
            sys.stderr.write(text + '\n')

    try:
        rerun = None if rerun_path is None else cfg.rerun_logger()
    except Exception as exc:  # noqa: B902 - the SDK raises many kinds; name the cause
        raise UsageError(f'--rerun: cannot record to {rerun_path}: {exc}') from None
    report = ReportFile(report_path)
    topics = (args.probes_topic, args.rotor_state_topic, args.truth_topic)
    analysis = BagAnalysis(cfg, report.add, rerun=rerun, on_log=log, topics=topics)
    stream = MessageStream(info, analysis.topics)
    t_first = t_last = None
    t0, c0 = time.perf_counter(), time.process_time()
    # The objects of the imports (numba, scipy, Rerun) are never garbage: kept out of the
    # collector's full passes while the bag streams (0.21 s -> 0.06 s of collections on
    # a 10-minute bag), and handed back afterwards.
    gc.freeze()
    try:
        shown = 0.0
        for msg in stream:
            analysis.feed(msg)
            t_first = msg.log_time_ns if t_first is None else t_first
            t_last = msg.log_time_ns
            if bar is not None:
                pos = (t_last - (info.start_ns or t_first)) * 1e-9
                if pos - shown >= 1.0:
                    bar.update(pos - shown)
                    shown = pos
    except KeyboardInterrupt:
        info.warnings.append('interrupted: the report and the recording end here')
    finally:
        gc.unfreeze()
        if bar is not None:
            bar.close()
        report.close()
        analysis.close()
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    recorded = 0.0 if t_first is None else (t_last - t_first) * 1e-9
    probes_topic = analysis.topics[0]
    if not stream.topic_channels.get(probes_topic):
        names = sorted({c.topic for c in stream.channels.values()})
        info.warnings.append(f'no messages on {probes_topic} (the bag has '
                             f'{", ".join(names) or "no topics"}; see --probes-topic)')
    for topic, ids in sorted(stream.topic_channels.items()):
        if len(ids) > 1:
            info.warnings.append(f'{topic} has {len(ids)} channels (several recorders or '
                                 'writers); their messages were merged in log-time order')
    share = agreement(analysis.detector, analysis.truth) if analysis.truth else None
    final = analysis.final_friction
    if analysis.final_friction_missing:
        info.warnings.append(analysis.final_friction_missing)
    d = {
        'bag': str(info.path), 'files': [str(f) for f in info.files],
        'messages': analysis.messages, 'undecodable': analysis.undecodable,
        'recorded_s': recorded, 'elapsed_s': elapsed, 'cpu_s': cpu,
        'elapsed_over_recorded': elapsed / recorded if recorded > 0 else None,
        'windows': analysis.windows, 'blocks': analysis.core.blocks,
        'blocks_dropped': analysis.core.dropped, 'window_restarts': analysis.core.resets,
        'report': str(report_path), 'recording': None if rerun_path is None else str(rerun_path),
        'segments': _segments_json(analysis.detector),
        'truth_segments': _segments_json(analysis.truth),
        'agreement': share, 'faults': analysis.faults(),
        'friction': None if final is None else _json_values(final.as_dict()),
        'log': [asdict(line) for line in analysis.log_lines], 'warnings': info.warnings,
    }
    if args.json:
        print(json.dumps(d, allow_nan=False, default=str))
        return 0
    for w in info.warnings:
        sys.stderr.write(f'rotor-monitor analyze: warning: {w}\n')
    ratio = f'{recorded / elapsed:.0f}x real time' if elapsed > 0 and recorded > 0 else ''
    lines = [f'{info.path}: {analysis.messages} messages, {recorded:.1f} s recorded, analysed '
             f'in {elapsed:.2f} s ({ratio}); {analysis.core.blocks} probe blocks '
             f'({analysis.core.dropped} dropped), {analysis.windows} windows',
             f'Report:    {report_path}']
    if rerun_path is not None:
        lines.append(f'Recording: {rerun_path} (open it: rerun {rerun_path})')
    lines += format_segments('Regimes of the detector (one report per window; time from the '
                             'first probe block):', regime_segments(analysis.detector))
    if analysis.truth:
        lines += format_segments(f'Ground truth of the sim ({args.truth_topic}):',
                                 regime_segments(analysis.truth))
    if share is not None:
        lines.append(f'Detector agrees with the ground truth in {100 * share:.0f}% of its '
                     f'{len(analysis.detector)} windows')
    if final is not None:
        lines.append(f'Friction estimate after all {final.windows} windows: {final.text}')
    faults = analysis.faults()
    lines.append('Input faults (as the live detector reports them):' if faults
                 else 'Input faults: none')
    for kind, f in faults.items():
        lines.append(f'    {kind:<24} {f["level"]:<5} {f["count"]:6d}x  last: {f["detail"]}')
    print('\n'.join(lines))
    return 0
