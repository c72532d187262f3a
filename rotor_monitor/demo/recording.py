"""The detector's recording: keeping a previous one, ``rerun rrd verify``, its contents."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path
import shutil
import subprocess
import sys
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from rotor_monitor.viz.sink import fresh_path, rotated_path, run_files


def keep_previous(path: Path) -> List[Tuple[Path, Path]]:
    """
    Move a previous run's recording at ``path``, with its rotations, aside.

    The new names are the ones the detector gives a run that finds ``path`` taken
    (:func:`rotor_monitor.viz.sink.fresh_path`): ``name_<UTC>.rrd``, its rotations
    ``name_<UTC>.0001.rrd``, ..., stamped with the time the previous run last wrote.

    Parameters
    ----------
    path : pathlib.Path
        Where this run will record.

    Returns
    -------
    list of (pathlib.Path, pathlib.Path)
        Each moved file and its new name; empty if nothing was recorded at ``path``.

    """
    files = run_files(str(path))
    if not files:
        return []
    written = datetime.fromtimestamp(max(f.stat().st_mtime for f in files), timezone.utc)
    target = fresh_path(str(path), written)
    moves = []
    for old in files:
        index = 0 if old == path else int(old.stem.rsplit('.', 1)[1])
        new = Path(rotated_path(target, index))
        # fresh_path chose a name none of whose files exist, so nothing is replaced; the
        # same directory makes it a rename, nothing is copied.
        old.rename(new)
        moves.append((old, new))
    return moves


def verify_recording(path: Path, rerun: Optional[str] = None) -> Tuple[bool, str]:
    """
    Check an .rrd file with ``rerun rrd verify``.

    Parameters
    ----------
    path : pathlib.Path
        The recording.
    rerun : str, optional
        The rerun program (default: the one beside this interpreter, else on PATH).

    Returns
    -------
    (ok, output) : (bool, str)
        Whether it verified, and what rerun printed.

    """
    rerun = rerun or str(Path(sys.executable).with_name('rerun'))
    if not Path(rerun).is_file():
        rerun = shutil.which('rerun') or 'rerun'
    proc = subprocess.run([rerun, 'rrd', 'verify', str(path)], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    return proc.returncode == 0, (proc.stdout + proc.stderr).strip()


def recording_contents(path: Path) -> Dict[str, Dict[str, int]]:
    """
    Read an .rrd file back with rerun's own API: what each entity holds on each timeline.

    Works with rerun-sdk 0.23 (``rerun.dataframe``) and with the releases that replaced
    it by ``rerun.chunk`` (0.41).

    Parameters
    ----------
    path : pathlib.Path
        The recording.

    Returns
    -------
    dict
        Entity path -> {timeline name: rows on it}; static data counts under 'static'.
        With ``rerun.dataframe`` the rows are the distinct index values.

    """
    out: Dict[str, Dict[str, int]] = {}
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        RrdReader = None  # noqa: N806 - the class, when this rerun has it
    if RrdReader is not None:
        for chunk in RrdReader(str(path)).stream().to_chunks():
            counts = out.setdefault(chunk.entity_path, {})
            for timeline in (['static'] if chunk.is_static else chunk.timeline_names):
                counts[timeline] = counts.get(timeline, 0) + chunk.num_rows
        return out
    import rerun.dataframe as rdf

    recording = rdf.load_recording(str(path))
    schema = recording.schema()
    timelines = [c.name for c in schema.index_columns()]
    for column in schema.component_columns():
        counts = out.setdefault(column.entity_path, {})
        if column.is_static:
            counts['static'] = max(counts.get('static', 0), 1)
            continue
        for timeline in timelines:
            table = recording.view(index=timeline, contents=column.entity_path
                                   ).select().read_all()
            counts[timeline] = max(counts.get(timeline, 0), table.num_rows)
    return out


def series_stamps(path: Path, entity: str, timeline: str = 'stamp') -> np.ndarray:
    """
    Read back the times at which an entity of an .rrd file holds data on a timeline.

    Parameters
    ----------
    path : pathlib.Path
        The recording (one file of a rotated set).
    entity : str
        Entity path, e.g. ``'/speed/rotor'`` (one row per analysis window).
    timeline : str
        Timeline name (the detector logs on ``stamp``).

    Returns
    -------
    numpy.ndarray
        The times [s] in increasing order (timestamps as seconds since the epoch,
        durations as seconds), one per row.

    """
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        RrdReader = None  # noqa: N806 - the class, when this rerun has it
    parts = []
    if RrdReader is not None:
        for chunk in RrdReader(str(path)).stream().to_chunks():
            if chunk.entity_path == entity and not chunk.is_static and \
                    timeline in chunk.timeline_names:
                parts.append(_ns(chunk.to_record_batch().column(timeline)))
    else:  # rerun-sdk 0.23
        import rerun.dataframe as rdf

        table = rdf.load_recording(str(path)).view(index=timeline, contents=entity
                                                   ).select().read_all()
        parts.append(_ns(table.column(timeline)))
    ns = np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)
    return ns * 1e-9


def _ns(column: Any) -> np.ndarray:
    """Return an Arrow timestamp or duration column as int64 nanoseconds."""
    # Arrow gives datetime64[ns] or timedelta64[ns]; a table's column is chunked.
    values = column.to_numpy() if hasattr(column, 'num_chunks') else \
        column.to_numpy(zero_copy_only=False)
    return np.asarray(values).astype(np.int64)
