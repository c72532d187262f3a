"""
A sweep's output: a Parquet folder of parts or a CSV file, written as chunks complete.

:class:`SweepWriter` streams rows and reads back the ones already written, so that
:func:`rotor_monitor.core.sweep.run_sweep` resumes an interrupted sweep
(:func:`_done_points` refuses an output of another sweep).
"""

from __future__ import annotations

import csv
import os
from typing import Any, Dict, List

from rotor_monitor.core.sweep_spec import ROW_COLUMNS, SweepSpec


class SweepOutputError(ValueError):
    """The output cannot be used: it holds another sweep or cannot be written."""


_BOOL = {'unbalance', 'converged'}
_INT = {'point', 'period_multiplicity'}
_STR = {'start', 'regime', 'criterion', 'reason'}


def _arrow_schema():
    import pyarrow as pa
    types = []
    for c in ROW_COLUMNS:
        if c in _BOOL:
            t = pa.bool_()
        elif c in _INT:
            t = pa.int64()
        elif c in _STR:
            t = pa.string()
        else:
            t = pa.float64()
        types.append(pa.field(c, t))
    return pa.schema(types)


def _csv_value(v: Any) -> str:
    if v is None:
        return ''
    if isinstance(v, bool):
        return '1' if v else '0'
    if isinstance(v, float):
        return repr(v)  # exact round trip
    return str(v)


def _from_csv(c: str, s: str) -> Any:
    if c in _STR:
        return s
    if s == '':
        return None
    if c in _BOOL:
        return s == '1'
    if c in _INT:
        return int(s)
    return float(s)


class SweepWriter:
    """
    Streams sweep rows to ``path`` (.parquet: a folder of parts; .csv: one file).

    Rows already in the output are read by :meth:`existing`; each :meth:`write` adds a
    chunk durably (a Parquet part is written to a temporary name and renamed; the CSV is
    flushed and synced), so that a killed sweep loses at most the chunks in flight.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        self.parquet = path.endswith('.parquet')
        if not (self.parquet or path.endswith('.csv')):
            raise SweepOutputError(f'must end in .parquet or .csv, got {path!r}')
        if self.parquet and os.path.exists(path) and not os.path.isdir(path):
            raise SweepOutputError(f'{path!r} exists and is not a Parquet folder')

    def existing(self) -> List[Dict[str, Any]]:
        """Rows already written (a CSV's half-written last line is dropped)."""
        if not os.path.exists(self.path):
            return []
        if self.parquet:
            import pyarrow.parquet as pq
            parts = sorted(f for f in os.listdir(self.path)
                           if f.startswith('part-') and f.endswith('.parquet'))
            rows: List[Dict[str, Any]] = []
            for f in parts:
                rows.extend(pq.read_table(os.path.join(self.path, f)).to_pylist())
            return rows
        with open(self.path, 'rb+') as fh:
            data = fh.read()
            if data and not data.endswith(b'\n'):
                cut = data.rfind(b'\n') + 1
                fh.truncate(cut)
                data = data[:cut]
        lines = data.decode('utf-8').splitlines()
        if not lines:
            return []
        reader = csv.reader(lines)
        head = next(reader)
        if tuple(head) != ROW_COLUMNS:
            raise SweepOutputError(f'{self.path!r} exists and is not a sweep of this version '
                                   '(other columns)')
        return [{c: _from_csv(c, s) for c, s in zip(head, r)} for r in reader if r]

    def write(self, rows: List[Dict[str, Any]]) -> None:
        """Append a chunk of rows durably."""
        if not rows:
            return
        if self.parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq
            os.makedirs(self.path, exist_ok=True)
            first = min(r['point'] for r in rows)
            name = os.path.join(self.path, f'part-{first:012d}.parquet')
            tmp = os.path.join(self.path, f'.part-{first:012d}.{os.getpid()}.tmp')
            pq.write_table(pa.Table.from_pylist(rows, schema=_arrow_schema()), tmp)
            os.replace(tmp, name)
            return
        new = not os.path.exists(self.path) or os.path.getsize(self.path) == 0
        with open(self.path, 'a', encoding='utf-8', newline='') as fh:
            w = csv.writer(fh, lineterminator='\n')
            if new:
                w.writerow(ROW_COLUMNS)
            for r in rows:
                w.writerow([_csv_value(r[c]) for c in ROW_COLUMNS])
            fh.flush()
            os.fsync(fh.fileno())

    def finish(self) -> None:
        """Put a complete CSV in grid order (atomically; Parquet parts are in order)."""
        if self.parquet or not os.path.exists(self.path):
            return
        rows = sorted(self.existing(), key=lambda r: r['point'])
        tmp = f'{self.path}.{os.getpid()}.tmp'
        with open(tmp, 'w', encoding='utf-8', newline='') as fh:
            w = csv.writer(fh, lineterminator='\n')
            w.writerow(ROW_COLUMNS)
            for r in rows:
                w.writerow([_csv_value(r[c]) for c in ROW_COLUMNS])
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)


def read_sweep(path: str) -> List[Dict[str, Any]]:
    """Read the rows of a sweep output (.parquet folder or .csv), sorted by grid point."""
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    return sorted(SweepWriter(path).existing(), key=lambda r: r['point'])


def _done_points(spec: SweepSpec, rows: List[Dict[str, Any]]) -> Dict[int, Dict[str, Any]]:
    """Rows of this sweep by point; any row of another sweep refuses the output."""
    settings = spec.settings()
    done = {}
    for r in rows:
        i = r['point']
        if not (isinstance(i, int) and 0 <= i < len(spec)):
            raise SweepOutputError(f'holds another sweep (point {i} is off this grid); '
                                   'choose another output or remove it')
        want = {**spec.values(i), **settings}
        if any(r[k] != v for k, v in want.items()):
            raise SweepOutputError(f'holds another sweep (point {i} has other parameters or '
                                   'settings); choose another output or remove it')
        done[i] = r
    return done
