"""
A persistent on-disk cache of τ_rel columns: a restarted detector reuses what it computed.

A column (:class:`~rotor_monitor.friction.surrogate.TauRelColumn`) costs 30–60 core runs
(about 0.2 s of CPU); at one speed it never changes, so a detector that restarts on the
same machine need not compute it again.  Each column is one file
``rotor_monitor-column-<sha256>.npz`` named by the hash of its *key*: every input of
:func:`~rotor_monitor.friction.surrogate.compute_column` (β, ζ, R0, Rd, the unbalance
flag, γ, the bin centre Ω, every field of the surrogate's grid, the core's steady-state
settings) and :data:`FORMAT`, which is raised whenever the core or the column algorithm
changes their results.  The key is stored in the file too and checked on reading (a hash
collision or a stale file reads as a miss).

Rules for the user's disk:

* a file is only ever created, never replaced: it is written under a temporary name in
  the directory and then hard-linked to its final name, which fails if that name exists
  (a concurrent detector that wrote it first wins; both wrote the same column);
* nothing else in the directory is read, changed or deleted; a file of the cache's name
  that does not read as a valid column of its key (damaged, or not ours) is left alone
  and the column is computed;
* errors of the disk (read-only, full, missing directory that cannot be made) never stop
  the estimator: the column is used from memory and the error counted.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
import tempfile
import threading
from typing import Any, Dict, Optional, Union

import numpy as np

#: Version of the column's inputs → outputs; raise it when a change of the core or of
#: compute_column changes any column (old files then read as misses, and stay).
FORMAT = 1

PREFIX = 'rotor_monitor-column-'

#: Machine fields compute_column replaces (they are the column's own γ, Ω and μ axis).
SET_BY_COLUMN = frozenset({'mu', 'gamma', 'omega'})


class ColumnCache:
    """
    τ_rel columns on disk, keyed by everything that determines them.

    Parameters
    ----------
    directory : str or Path
        Where the column files live (made on the first store if missing).

    Attributes
    ----------
    hits, misses, stored, errors : int
        Columns read, looked up but absent (or invalid), written, and disk errors.

    """

    def __init__(self, directory: Union[str, Path]) -> None:
        self.directory = Path(directory).expanduser()
        self.hits = self.misses = self.stored = self.errors = 0
        self._lock = threading.Lock()

    @staticmethod
    def key(machine: Any, gamma: float, omega: float, config: Any,
            steady: Dict[str, float]) -> Dict[str, Any]:
        """
        Return the key of a column: every input of ``compute_column`` (JSON-safe).

        Floats are kept as ``repr`` strings, so that the key is exact to the last bit.
        """
        fields = {name: getattr(config, name) for name in config.__dataclass_fields__}
        # Every field of the machine but those compute_column sets itself (a field added
        # to RotorParams joins the key by itself).
        own = {name: getattr(machine, name) for name in machine.__dataclass_fields__
               if name not in SET_BY_COLUMN}
        return {
            'format': FORMAT,
            'machine': {k: _exact(v) for k, v in sorted(own.items())},
            'gamma': _exact(float(gamma)), 'omega': _exact(float(omega)),
            'surrogate': {k: _exact(v) for k, v in sorted(fields.items())},
            'steady': {k: _exact(v) for k, v in sorted(steady.items())},
        }

    def path(self, key: Dict[str, Any]) -> Path:
        """File of a key."""
        digest = hashlib.sha256(_canonical(key).encode()).hexdigest()
        return self.directory / f'{PREFIX}{digest}.npz'

    def load(self, key: Dict[str, Any]) -> Optional[Dict[str, np.ndarray]]:
        """
        Return the stored arrays ``mu``, ``tau``, ``cls`` and ``runs`` of a key, or None.

        None when there is no file, or the file is not a valid column of this key (it is
        then left as it is).
        """
        path = self.path(key)
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in ('key', 'mu', 'tau', 'cls', 'runs')}
        except FileNotFoundError:
            return self._count('misses', None)
        except Exception:  # noqa: B902 - damaged or foreign file: a miss, never an error
            return self._count('misses', None)
        mu, tau, cls = data['mu'], data['tau'], data['cls']
        valid = (str(data['key']) == _canonical(key) and mu.ndim == 1 and mu.size >= 2
                 and mu.dtype == np.float64 and tau.dtype == np.float64
                 and cls.dtype == np.int8 and tau.shape == mu.shape == cls.shape
                 and bool(np.all(np.diff(mu) > 0)))
        if not valid:
            return self._count('misses', None)
        return self._count('hits', data)

    def store(self, key: Dict[str, Any], mu: np.ndarray, tau: np.ndarray, cls: np.ndarray,
              runs: int) -> bool:
        """
        Write a column under its key unless a file of that name exists; True if written.

        Never raises on a disk error (counted in ``errors``).
        """
        path = self.path(key)
        tmp = None
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            if path.exists():
                return False
            fd, tmp = tempfile.mkstemp(prefix=f'.{PREFIX}', suffix='.tmp',
                                       dir=self.directory)
            with os.fdopen(fd, 'wb') as f:
                np.savez(f, key=np.array(_canonical(key)), mu=np.asarray(mu, np.float64),
                         tau=np.asarray(tau, np.float64), cls=np.asarray(cls, np.int8),
                         runs=np.array(int(runs)))
                f.flush()
                os.fsync(f.fileno())
            # A hard link fails if the name exists: an existing file is never replaced.
            os.link(tmp, path)
        except FileExistsError:
            return False
        except OSError:
            self._count('errors', None)
            return False
        finally:
            if tmp is not None:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass
        self._count('stored', None)
        return True

    def _count(self, name: str, value: Any) -> Any:
        with self._lock:
            setattr(self, name, getattr(self, name) + 1)
        return value


def _exact(value: Any) -> str:
    """Exact text of a number or flag (a NumPy scalar as the Python number it equals)."""
    value = value.item() if hasattr(value, 'item') else value
    return repr(value) if isinstance(value, bool) else repr(float(value))


def _canonical(key: Dict[str, Any]) -> str:
    return json.dumps(key, sort_keys=True, separators=(',', ':'))
