"""The τ_rel surrogate against independent exact core runs (classify)."""

import numpy as np
import pytest

from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.steady import classify
from rotor_monitor.friction import surrogate as surrogate_module
from rotor_monitor.friction.observations import critical_mu
from rotor_monitor.friction.surrogate import (compute_column, NO_BACKWARD, ROLLING,
                                              STICK_SLIP, SurrogateConfig, TauRelSurrogate)

BASE = RotorParams()


@pytest.fixture(scope='module')
def column():
    return compute_column(BASE, 0.05, 0.45)


def test_band_edges_are_root_found_on_the_core(column):
    lo, up = column.edges()
    tol = SurrogateConfig().mu_tol
    assert 0.15 < lo < up < 0.4
    p = BASE.replace(gamma=0.05, omega=0.45)
    assert classify(p.replace(mu=lo - tol)).regime not in (Regime.STICK_SLIP.value,
                                                           Regime.PURE_ROLLING.value)
    assert classify(p.replace(mu=lo)).regime == Regime.STICK_SLIP.value
    assert classify(p.replace(mu=up - tol)).regime == Regime.STICK_SLIP.value
    assert classify(p.replace(mu=up)).regime == Regime.PURE_ROLLING.value
    # The paper: the analytic Ω_c curve follows the lower edge of the stick–slip band.
    assert lo == pytest.approx(float(critical_mu(0.45, BASE, 0.05)), rel=0.02)


def test_tau_rel_between_samples_matches_the_core(column):
    lo, up = column.edges()
    rng = np.random.default_rng(3)
    mus = rng.uniform(lo + 0.002, up - 0.002, 5)
    got = column.evaluate(mus)
    for mu, tau in zip(mus, got):
        exact = classify(BASE.replace(gamma=0.05, omega=0.45, mu=float(mu))).tau_rel
        assert tau == pytest.approx(exact, abs=0.006)
    ev = column.evaluate(np.array([0.5 * lo, lo - 0.01, up + 0.01, 0.99]))
    assert np.isnan(ev[0]) and np.isnan(ev[1]) and ev[2] == 1.0 and ev[3] == 1.0
    assert set(np.unique(column.cls)) == {NO_BACKWARD, STICK_SLIP, ROLLING}


def test_background_worker_gives_the_inline_column():
    cfg = SurrogateConfig(coarse=7)
    bg = TauRelSurrogate(BASE, cfg, background=True)
    k = bg.bin_of(0.3)
    assert bg.request(0.05, k) is None            # never blocks the caller
    assert bg.wait(60.0)
    col = bg.get(0.05, k)
    inline = TauRelSurrogate(BASE, cfg, background=False).request(0.05, k)
    np.testing.assert_array_equal(col.mu, inline.mu)
    np.testing.assert_array_equal(col.tau, inline.tau)
    assert bg.pending() == 0 and bg.runs() == col.runs
    assert bg.bin_centre(k) == pytest.approx(0.3, rel=0.006)


def test_worker_failure_reaches_the_caller(monkeypatch):
    def broken(*args, **kwargs):
        raise FloatingPointError('core exploded')

    monkeypatch.setattr(surrogate_module, 'classify', broken)
    bg = TauRelSurrogate(BASE, background=True)
    bg.request(0.05, 10)
    bg.wait(10.0)
    with pytest.raises(RuntimeError, match='core exploded'):
        bg.request(0.05, 11)
    with pytest.raises(FloatingPointError):
        TauRelSurrogate(BASE, background=False).request(0.05, 10)


def test_close_stops_the_worker_thread():
    bg = TauRelSurrogate(BASE, SurrogateConfig(coarse=5), background=True)
    for k in range(-120, -110):          # more work than it finishes before close
        bg.request(0.05, k)
    thread = bg._thread
    bg.close()
    assert not thread.is_alive()
    with pytest.raises(RuntimeError, match='closed'):
        bg.request(0.05, -100)
    bg.close()                           # idempotent
