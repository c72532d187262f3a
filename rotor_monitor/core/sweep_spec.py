"""
A sweep's grid (:class:`SweepSpec`), its row columns and the task every backend runs.

:func:`rotor_monitor.core.sweep.run_sweep` sends :meth:`SweepSpec.as_task` and chunks of
grid indices to :func:`classify_chunk` on whichever backend runs the sweep
(:mod:`rotor_monitor.core.sweep_backends`); the rows it returns have ``ROW_COLUMNS``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import math
import os
from typing import Any, Dict, List, Sequence, Tuple

from rotor_monitor.core import defaults
from rotor_monitor.core.analytic import critical_speed, mu_lim
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.simulate import FilippovError
from rotor_monitor.core.steady import classify, SteadyResult


#: Parameters that may be grid axes, in grid order (the first varies fastest).
AXES = ('omega', 'mu', 'gamma', 'beta', 'zeta', 'r0', 'rd')

#: Settings that identify a sweep besides its points (a resumed output must match them).
SETTINGS = ('unbalance', 'start', 'tol', 'max_time')
#: Columns of a sweep row: grid index, parameters, settings, then the steady result.
RESULT_FIELDS = tuple(f.name for f in fields(SteadyResult) if f.name != 'start')
ROW_COLUMNS = ('point',) + AXES + SETTINGS + RESULT_FIELDS
#: ``criterion`` of a row whose integration failed (its ``regime`` is the failure kind).
FAILED = 'integration_failed'


@dataclass(frozen=True)
class SweepSpec:
    """
    A grid of parameter points and the classification settings.

    Parameters
    ----------
    base : RotorParams
        Parameters of the axes not given, and the unbalance switch.
    axes : dict
        Values of each varied parameter (names from ``AXES``); the grid is their product,
        the first of ``AXES`` varying fastest (point index row-major from the last).
    start, tol, max_time
        As for :func:`rotor_monitor.core.steady.classify`.

    """

    base: RotorParams
    axes: Dict[str, Tuple[float, ...]] = field(default_factory=dict)
    start: str = 'backward'
    tol: float = defaults.STEADY_TOL
    max_time: float = defaults.MAX_TIME

    def __post_init__(self) -> None:
        unknown = set(self.axes) - set(AXES)
        if unknown:
            raise ValueError(f'sweep axes must be among {AXES}, got {sorted(unknown)}')
        full = {a: tuple(float(v) for v in self.axes.get(a, (getattr(self.base, a),)))
                for a in AXES}
        if any(len(v) == 0 for v in full.values()):
            raise ValueError('every sweep axis needs at least one value')
        object.__setattr__(self, 'axes', full)

    def __len__(self) -> int:
        return math.prod(len(v) for v in self.axes.values())

    def values(self, i: int) -> Dict[str, float]:
        """Return the parameter values of grid point i."""
        out = {}
        for a in AXES:
            vs = self.axes[a]
            i, j = divmod(i, len(vs))
            out[a] = vs[j]
        return out

    def params(self, i: int) -> RotorParams:
        """Return the RotorParams of grid point i (validated)."""
        return self.base.replace(**self.values(i))

    def settings(self) -> Dict[str, Any]:
        """Return the settings columns of every row."""
        return {'unbalance': bool(self.base.unbalance), 'start': self.start,
                'tol': float(self.tol), 'max_time': float(self.max_time)}

    def as_task(self) -> Dict[str, Any]:
        """Return a plain, picklable description for workers."""
        return {'base': self.base.as_dict(), 'axes': {a: list(v) for a, v in self.axes.items()},
                'start': self.start, 'tol': self.tol, 'max_time': self.max_time}

    @classmethod
    def from_task(cls, d: Dict[str, Any]) -> 'SweepSpec':
        """Rebuild from :meth:`as_task`."""
        return cls(RotorParams(**d['base']), {a: tuple(v) for a, v in d['axes'].items()},
                   d['start'], d['tol'], d['max_time'])


def classify_chunk(task: Dict[str, Any], points: Sequence[int]) -> List[Dict[str, Any]]:
    """
    Classify grid points of a sweep; the task function of every backend.

    Parameters
    ----------
    task : dict
        :meth:`SweepSpec.as_task`.
    points : sequence of int
        Grid indices.

    Returns
    -------
    list of dict
        One row (``ROW_COLUMNS``) per point.  A point whose integration fails
        (:class:`~rotor_monitor.core.simulate.FilippovError`) has a row of its own: regime
        the failure kind (e.g. 'diverged'), criterion ``FAILED``, converged False, the
        error text as reason, tau_end where it stopped, the analytic omega_c and mu_lim,
        NaN statistics.

    """
    spec = SweepSpec.from_task(task)
    rows = []
    for i in points:
        p = spec.params(int(i))
        try:
            r = classify(p, start=spec.start, tol=spec.tol, max_time=spec.max_time).as_dict()
        except FilippovError as err:
            # The point is done (a rerun would fail the same way); the sweep goes on.
            r = failed_result(p, err)
        row = {'point': int(i), **spec.values(int(i)), **spec.settings()}
        row.update({k: r[k] for k in RESULT_FIELDS})
        rows.append(row)
    return rows


def failed_result(params: RotorParams, err: FilippovError) -> Dict[str, Any]:
    """
    Return the result fields of a point whose integration failed.

    Parameters
    ----------
    params : RotorParams
        The point.
    err : FilippovError
        The failure.

    Returns
    -------
    dict
        ``RESULT_FIELDS``: see :func:`classify_chunk`.

    """
    nan = math.nan
    oc = float(critical_speed(params.mu, params.beta, params.zeta, params.gamma, params.r0,
                              params.rd))
    return {'regime': getattr(err, 'kind', 'failed'), 'tau_rel': nan, 'whirl_frequency': nan,
            'mean_radius': nan, 'r_min': nan, 'r_max': nan, 'contact_fraction': nan,
            'period': None, 'crossings': nan, 'converged': False,
            'tau_end': float(getattr(err, 'tau', nan)), 'period_multiplicity': 0,
            'omega_c': None if math.isnan(oc) else oc,
            'mu_lim': float(mu_lim(params.beta, params.zeta, params.gamma)),
            'criterion': FAILED, 'reason': ' '.join(str(err).split()), 'stretch': nan}


def warm_engine() -> str:
    """Load (or compile) the engine in this process; returns host:pid (a warm-up task)."""
    classify(RotorParams(), max_time=100.0)
    return f'{os.uname().nodename}:{os.getpid()}'
