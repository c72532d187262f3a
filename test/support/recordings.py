# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""Reading recordings back with the Rerun SDK (0.23.1 to 0.46), for the tests."""

from pathlib import Path
from typing import List, Tuple
import warnings

from rotor_monitor.viz import TIMELINE

SUFFIXES = {'scalars': ('scalars', ':Scalar'), 'labels': ('labels', ':Text'),
            'text': ('text', ':Text'), 'positions': ('positions', ':Position2D'),
            'blob': ('blob', ':Blob'),
            '': ('',)}


def rows(path: Path, entity: str, suffix: str) -> List[Tuple[int, list]]:
    """Return (stamp ns, values) of the column of ``entity`` named like ``suffix``."""
    import rerun as rr

    ends = SUFFIXES[suffix]
    out: List[Tuple[int, list]] = []
    if hasattr(rr, 'dataframe') and hasattr(rr.dataframe, 'load_recording'):
        rec = rr.dataframe.load_recording(str(path))
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            tbl = rec.view(index=TIMELINE, contents=entity).select().read_all()
        cols = [n for n in tbl.schema.names if n.startswith(entity + ':')
                and n.endswith(ends)]
        if not cols or tbl.num_rows == 0:
            return out
        t = tbl.column(TIMELINE).to_numpy().astype('int64')
        for ti, v in zip(t, tbl.column(cols[0]).to_pylist()):
            if v is not None:
                out.append((int(ti), v))
        return out
    from rerun.chunk import RrdReader
    for ch in RrdReader(str(path)).stream():
        if ch.entity_path != entity or ch.is_static or TIMELINE not in ch.timeline_names:
            continue
        rb = ch.to_record_batch()
        cols = [n for n in rb.schema.names if n.endswith(ends) and ':' in n]
        if not cols:
            continue
        t = rb.column(TIMELINE).to_numpy().astype('int64')
        out += [(int(ti), v) for ti, v in zip(t, rb.column(cols[0]).to_pylist())
                if v is not None]
    return sorted(out, key=lambda r: r[0])
