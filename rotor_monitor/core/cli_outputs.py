"""
The command line's outputs: the rules for their paths, and the usage error.

Every verb refuses an output it cannot write or that exists (nothing of the user's is
overwritten), in one line naming the option; ``simulate`` writes its files here.
"""

from __future__ import annotations

import json
import os
from typing import Any, TYPE_CHECKING

if TYPE_CHECKING:  # the module is imported for --help: no numpy, no model
    from rotor_monitor.core.params import RotorParams


class UsageError(Exception):
    """A bad command-line value; the message names the flag."""


def check_writable(flag: str, path: str) -> None:
    """
    Refuse an output whose folder does not exist or is not writable, or that is a folder.

    Parameters
    ----------
    flag : str
        The option (or argument) naming the output, for the message.
    path : str
        The file (or a ``.parquet`` folder) to write; its folder is never created.

    Raises
    ------
    UsageError
        Naming ``flag`` and the folder or path.

    """
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f'{flag}: folder {folder!r} does not exist')
    if not os.access(folder, os.W_OK):
        raise UsageError(f'{flag}: folder {folder!r} is not writable')
    if os.path.isdir(path) and not path.endswith('.parquet'):
        raise UsageError(f'{flag}: {path!r} is a folder')


def refuse_existing(path: Any, what: str) -> None:
    """
    Refuse to overwrite: raise if ``path`` exists (a dangling symlink counts).

    Parameters
    ----------
    path : str or os.PathLike
        A file or folder the command would write.
    what : str
        What it is, for the message (the flag, or the file's role).

    Raises
    ------
    UsageError
        Naming ``what`` and ``path``.

    """
    if os.path.lexists(path):
        raise UsageError(f'{what} {os.fspath(path)} exists; refusing to overwrite it (choose '
                         'another name or remove it)')


def cannot_write(flag: str, path: str, err: OSError) -> UsageError:
    """Return the error of an output that the system refused (naming the option)."""
    where = 'it' if err.filename in (None, path) else err.filename
    return UsageError(f'{flag} {path}: cannot write {where} ({err.strerror or err})')


def write_trajectory(tr: Any, p: 'RotorParams', output: str, ev_path: str) -> None:
    """Write ``simulate``'s files: .npz (events inside, ``ev_path == output``) or CSVs."""
    import numpy as np
    cols = ('tau', 'x', 'y', 'r', 'dr', 'phi', 'dphi', 'theta', 'vrel', 'mode')
    ev = tr.events
    # 'x': a file that appeared since cmd_simulate checked is not overwritten either.
    if ev_path == output:
        with open(output, 'xb') as fh:
            np.savez_compressed(fh, **{c: getattr(tr, c) for c in cols},
                                event_tau=ev.tau, event_kind=ev.kind, event_mode=ev.mode,
                                params=json.dumps(p.as_dict()))
    else:
        data = np.column_stack([getattr(tr, c) for c in cols])
        with open(output, 'x', encoding='utf-8') as fh:
            np.savetxt(fh, data, delimiter=',', header=','.join(cols), comments='',
                       fmt=['%.12g'] * 9 + ['%d'])
        from rotor_monitor.core.modes import EventKind, Mode
        with open(ev_path, 'x', encoding='utf-8') as fh:
            fh.write('tau,kind,mode_after,x,y\n')
            for t, k, m, x, y in zip(ev.tau, ev.kind, ev.mode, ev.x, ev.y):
                fh.write(f'{t:.15g},{EventKind(int(k)).name.lower()},'
                         f'{Mode(int(m)).name.lower()},{x:.12g},{y:.12g}\n')
