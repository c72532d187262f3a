"""
The model's ground truth of one simulated block (ROS-free).

:func:`block_stats` sums the exact durations between the integrator's located events
(contact, separation, stick, slip, crossing) inside the block; :func:`ground_truth`
turns them and the block's last sample into the key/values of ``sim/ground_truth``
(:data:`TRUTH_KEYS`), nondimensional with the model's names (docs/model.md) and in SI.
The statistics are a numba kernel: the node's per-block cost must stay small against the
integrator's.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, List, Optional, Sequence, Tuple

import numba as nb
import numpy as np

from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.interface.diagnostics import OK, Status
from rotor_monitor.sim.params import SimConfig

_jit = nb.njit(cache=True, nogil=True)


@dataclass(frozen=True)
class BlockStats:
    """
    Exact statistics of one block, from the located events of the integrator.

    Attributes
    ----------
    duration : float
        Nondimensional length of the block interval [τ0, τ0 + n dt).
    contact_fraction : float
        Fraction of it in contact (R ≥ R0).
    stick_fraction : float
        Fraction of it on Σs (pure rolling / sticking).
    crossings, contacts, separations, sticks, slips : int
        Events of each kind inside the interval.
    mean_vrel : float
        Mean V_rel over the contact samples (NaN without contact).
    regime : Regime
        regime_from_stats(contact_fraction, stick_fraction, crossings, mean_vrel).

    """

    duration: float
    contact_fraction: float
    stick_fraction: float
    crossings: int
    contacts: int
    separations: int
    sticks: int
    slips: int
    mean_vrel: float
    regime: Regime


# Layout of the kernel's output vector.
_O_DUR = 0        # 4 durations by Mode
_O_COUNT = 4      # 5 event counts by EventKind
_O_PRESENT = 9    # 4 flags: the mode occurs in the block
_O_MEAN = 13      # mean V_rel over the contact samples
_O_NCONTACT = 14  # number of contact samples (−1: events out of time order)
_O_SIZE = 15


@_jit
def _stats_kernel(t0, tau_end, ev_tau, ev_kind, ev_mode, mode, vrel, out):
    """Mode durations, event counts and mean V_rel of a block, into ``out``."""
    cur = mode[0]
    last = t0
    out[_O_PRESENT + cur] = 1.0
    for j in range(ev_tau.shape[0]):
        t = ev_tau[j]
        if t <= t0 or t > tau_end:
            continue
        if t < last:
            out[_O_NCONTACT] = -1.0
            return
        out[_O_DUR + cur] += t - last
        last = t
        out[_O_COUNT + ev_kind[j]] += 1.0
        cur = ev_mode[j]
        out[_O_PRESENT + cur] = 1.0
    out[_O_DUR + cur] += tau_end - last
    n_contact = 0
    acc = 0.0
    for k in range(mode.shape[0]):
        if mode[k] != 0:
            n_contact += 1
            acc += vrel[k]
    out[_O_MEAN] = acc / n_contact if n_contact else math.nan
    out[_O_NCONTACT] = n_contact


def block_stats(traj: Any, tau_end: float) -> BlockStats:
    """
    Compute the exact mode durations and event counts of a block.

    Parameters
    ----------
    traj : Trajectory
        The block as returned by ``Simulator.advance`` (samples from ``traj.tau[0]``).
    tau_end : float
        End of the block interval (``sim.tau`` after the advance).

    Returns
    -------
    BlockStats
        Durations are summed between the events inside (τ0, τ_end], whose ``mode`` is the
        mode after them, starting from the mode of the first sample.

    """
    t0 = float(traj.tau[0])
    tau_end = float(tau_end)
    total = tau_end - t0
    ev = traj.events
    ev_tau, ev_kind, ev_mode = ev.tau, ev.kind, ev.mode
    mode, vrel = traj.mode, traj.vrel
    out = np.zeros(_O_SIZE)
    _stats_kernel(t0, tau_end, ev_tau, ev_kind, ev_mode, mode, vrel, out)
    if out[_O_NCONTACT] < 0:  # events out of time order: sort them, then the same kernel
        order = np.argsort(ev_tau, kind='stable')
        out[:] = 0.0
        _stats_kernel(t0, tau_end, ev_tau[order], ev_kind[order], ev_mode[order], mode,
                      vrel, out)
    n_contact = int(out[_O_NCONTACT])
    present = out[_O_PRESENT:_O_PRESENT + 4]
    n_present = int(present.sum())
    free, stick = int(Mode.FREE), int(Mode.STICK)
    # Exact 0 and 1 where a mode is absent or alone, so that round-off of the summed spans
    # cannot turn "always in contact" into 0.9999999999.
    if not present[free]:
        cf = 1.0
    elif n_present == 1:
        cf = 0.0
    else:
        cf = min(max((total - float(out[_O_DUR + free])) / total, 0.0), 1.0) \
            if total > 0 else 0.0
    if not present[stick]:
        sf = 0.0
    elif n_present == 1:
        sf = 1.0
    else:
        sf = min(max(float(out[_O_DUR + stick]) / total, 0.0), 1.0) if total > 0 else 0.0
    counts = [int(c) for c in out[_O_COUNT:_O_COUNT + 5]]
    crossings = counts[EventKind.CROSSING]
    mean_vrel = float(out[_O_MEAN])
    regime = regime_from_stats(cf, sf, crossings, 0.0 if n_contact == 0 else mean_vrel)
    return BlockStats(duration=total, contact_fraction=cf, stick_fraction=sf,
                      crossings=crossings, contacts=counts[EventKind.CONTACT],
                      separations=counts[EventKind.SEPARATION],
                      sticks=counts[EventKind.STICK], slips=counts[EventKind.SLIP],
                      mean_vrel=mean_vrel, regime=regime)


def _fmt(value: float) -> str:
    return 'nan' if value != value else repr(float(value))


#: Keys of the ground truth, in the order of :func:`ground_truth`'s values.  The first
#: nine are the interface contract; nondimensional keys use the model's names
#: (docs/model.md),
#: physical keys carry a unit suffix.
TRUTH_KEYS = (
    'regime', 'contact', 'sticking', 'vrel', 'radius', 'tau_rel', 'omega', 'omega_c',
    'whirl_speed', 'mode', 'contact_fraction', 'stick_fraction', 'crossings', 'mean_vrel',
    'vrel_m_s', 'radius_m', 'whirl_hz', 'speed_rpm', 'omega_c_rpm', 'mu', 'gamma',
    'stamp_ns', 'last_sample_ns', 'samples', 'sequence')


def truth_status(name: str, hardware_id: str, regime: Regime,
                 values: Sequence[str]) -> Status:
    """
    Return the ground truth of one block as the status the sim publishes (always OK).

    Parameters
    ----------
    name : str
        Status name (``'<node>: ground truth'``).
    hardware_id : str
        Machine name.
    regime : Regime
        The block's regime (the message).
    values : sequence of str
        The values of :func:`ground_truth`, in :data:`TRUTH_KEYS` order.

    """
    return Status(OK, name, regime.value, hardware_id, list(zip(TRUTH_KEYS, values)))


def ground_truth(cfg: SimConfig, traj: Any, tau_end: float, speed_rpm: float,
                 tau_rel: Optional[float], stamp_ns: int, sequence: int,
                 omega_c: Optional[float] = None) -> Tuple[Regime, List[str]]:
    """
    Return the regime and the ground-truth values of one block, in :data:`TRUTH_KEYS` order.

    ``regime`` and the ``*_fraction``/``crossings``/``mean_vrel`` keys are the exact
    statistics of the block interval (:func:`block_stats`); ``tau_rel`` is the exact τ_rel
    of the last completed relative-angle period; ``contact``, ``sticking``, ``mode``,
    ``vrel``, ``radius`` and ``whirl_speed`` (φ') are those of the block's last sample.

    Parameters
    ----------
    cfg : SimConfig
        Configuration (scale, model coefficients).
    traj : Trajectory
        The block.
    tau_end : float
        End of the block interval.
    speed_rpm : float
        Speed at the block's first sample (it ramps linearly within a ramp block).
    tau_rel : float or None
        ``sim.tau_rel_last_period`` (None before the first period: 'nan').
    stamp_ns : int
        Stamp of the block's first sample.
    sequence : int
        Index of the block since the start.
    omega_c : float, optional
        Ω_c of the machine (``cfg.critical_speed()``), passed by a caller that keeps it
        per configuration instead of solving Eq. (19) per block.

    Returns
    -------
    tuple
        (Regime of the block, list of value strings).

    """
    st = block_stats(traj, tau_end)
    omega_c = cfg.critical_speed() if omega_c is None else omega_c
    mode = Mode(int(traj.mode[-1]))
    vrel, radius, dphi = float(traj.vrel[-1]), float(traj.r[-1]), float(traj.dphi[-1])
    n = len(traj.tau)
    last_ns = stamp_ns + int(round((n - 1) * 1e9 / cfg.sample_rate_hz))
    values = [
        st.regime.value,
        'false' if mode == Mode.FREE else 'true',
        'true' if mode == Mode.STICK else 'false',
        _fmt(vrel), _fmt(radius),
        _fmt(math.nan if tau_rel is None else tau_rel),
        _fmt(cfg.omega(speed_rpm)), _fmt(omega_c), _fmt(dphi),
        mode.name.lower(),
        _fmt(st.contact_fraction), _fmt(st.stick_fraction), str(st.crossings),
        _fmt(st.mean_vrel),
        _fmt(cfg.slip_speed_m_s(vrel)),
        _fmt(cfg.length_m(radius)),
        _fmt(cfg.whirl_hz(dphi)),
        _fmt(speed_rpm),
        _fmt(cfg.rpm(omega_c)),
        _fmt(cfg.mu), _fmt(cfg.gamma),
        str(stamp_ns), str(last_ns), str(n), str(sequence),
    ]
    return st.regime, values
