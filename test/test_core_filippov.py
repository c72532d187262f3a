"""The event-driven Filippov integrator against invariants, analytic results and scipy."""

import math
import time

import numpy as np
import pytest

from rotor_monitor.core import analytic as an
from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.reference import simulate_reference
from rotor_monitor.core.simulate import FilippovError, simulate, Simulator
from rotor_monitor.core.state import State

FIGURE_CASES = [(0.2, 0.2), (0.8, 0.3), (0.9, 0.16), (0.8, 0.16), (0.4, 0.2), (0.9, 0.2)]


def polar(tr):
    return np.stack([tr.r, tr.dr, tr.phi, tr.dphi, tr.theta], axis=-1)


def assert_modes_agree_with_states(tr, p, tol=1e-9, lie=True):
    """Every sample's mode must agree with its state (the Filippov partition)."""
    m = tr.mode
    h = tr.omega * p.rd + tr.r * tr.dphi
    free = m == Mode.FREE
    assert np.all(tr.r[free] <= p.r0 * (1 + tol))
    assert np.all(tr.r[~free] >= p.r0 * (1 - tol))
    assert np.all(h[m == Mode.SLIP_POS] >= -tol * p.omega * p.rd - 1e-12)
    assert np.all(h[m == Mode.SLIP_NEG] <= tol * p.omega * p.rd + 1e-12)
    st = m == Mode.STICK
    if st.any():
        x = polar(tr)[st]
        assert np.max(np.abs(h[st])) <= 1e-9
        assert np.all(tr.vrel[st] == 0.0)
        if not lie:  # the closed-form Lie derivatives are for constant speed
            return
        assert np.max(an.lf1h(x, p)) <= 1e-9
        assert np.min(an.lf2h(x, p)) >= -1e-9
        assert np.all(tr.vrel[st] == 0.0)


@pytest.mark.parametrize('omega, mu', FIGURE_CASES)
def test_sliding_set_invariants_hold_at_every_sample(omega, mu):
    p = RotorParams(omega=omega, mu=mu, gamma=0.05)
    tr = simulate(p, 400.0, 0.01, rtol=1e-10)
    assert_modes_agree_with_states(tr, p)


@pytest.mark.parametrize('omega', [0.15, 0.3, 0.55, 0.8, 1.0])
def test_pure_rolling_without_unbalance_matches_the_analytic_radius_and_whirl(omega):
    p = RotorParams(omega=omega, mu=0.3, gamma=0.05, unbalance=False)
    r_roll = float(an.rolling_radius(omega, p.beta, p.r0, p.rd))
    # Start off the equilibrium, on Σ at 3 % larger radius: the orbit must roll to it.
    start = State(Mode.STICK, (1.03 * r_roll, 0.0, 0.0, -omega * p.rd / (1.03 * r_roll), 0.0))
    sim = Simulator(p, start, rtol=1e-11, atol=1e-13)
    tr = sim.run_until(1500.0, 0.5)
    assert sim.mode == Mode.STICK
    assert len(tr.events) == 0
    assert tr.r[-1] == pytest.approx(r_roll, rel=1e-8)
    assert tr.dphi[-1] == pytest.approx(float(an.rolling_whirl_speed(omega)), rel=1e-8)


def test_free_flight_matches_the_closed_form_linear_response_through_the_centre():
    # With a clearance too large to touch, the motion is the linear one
    # z'' + 2ζ z' + (β − iγ) z = Ω² e^{iΩτ}, started exactly at the centre R = 0 (where the
    # polar form is singular; the engine integrates free flight in Cartesian coordinates).
    p = RotorParams(omega=0.3, mu=0.2, gamma=0.01, r0=1e4, rd=2e4)
    tr = simulate(p, 60.0, 0.05, start=State(Mode.FREE, (0.0, 0.0, 0.0, 0.0, 0.0)),
                  rtol=1e-12, atol=1e-14)
    zeta, k, om = p.zeta, p.beta - 1j * p.gamma, p.omega
    zp = om ** 2 / (k - om ** 2 + 2j * zeta * om)
    lam = np.roots([1.0, 2 * zeta, k])
    # z(0) = 0, z'(0) = 0 fix the homogeneous part.
    a = np.array([[1, 1], lam], dtype=complex)
    c = np.linalg.solve(a, [-zp, -1j * om * zp])
    t = tr.tau
    z = zp * np.exp(1j * om * t) + c[0] * np.exp(lam[0] * t) + c[1] * np.exp(lam[1] * t)
    np.testing.assert_allclose(tr.x, z.real, atol=1e-9)
    np.testing.assert_allclose(tr.y, z.imag, atol=1e-9)
    assert np.all(tr.mode == Mode.FREE)


@pytest.mark.parametrize('omega, mu, start', [
    (0.4, 0.2, 'backward'), (0.9, 0.16, 'backward'), (0.4, 0.2, 'forward'),
    (0.2, 0.2, 'forward')])
def test_compiled_engine_matches_the_plain_scipy_reference(omega, mu, start):
    p = RotorParams(omega=omega, mu=mu, gamma=0.05)
    fast = simulate(p, 40.0, 0.1, start=start, rtol=1e-12, atol=1e-14)
    ref = simulate_reference(p, 40.0, 0.1, start=start, rtol=1e-12, atol=1e-14)
    assert len(fast) == len(ref) == 400
    np.testing.assert_allclose(fast.x, ref.x, atol=1e-9)
    np.testing.assert_allclose(fast.y, ref.y, atol=1e-9)
    np.testing.assert_array_equal(fast.mode, ref.mode)
    assert len(fast.events) == len(ref.events) > 0
    np.testing.assert_array_equal(fast.events.kind, ref.events.kind)
    np.testing.assert_allclose(fast.events.tau, ref.events.tau, atol=1e-9)


def test_tau_rel_converges_as_the_tolerance_tightens():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    vals = []
    for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
        sim = Simulator(p, rtol=rtol, atol=rtol * 1e-2)
        sim.run_until(300.0)
        vals.append(sim.tau_rel_last_period)
    d = np.abs(np.diff(vals))
    assert d[-1] < 1e-9
    assert d[-1] < d[0]
    assert 0.0 < vals[-1] < 1.0


def test_two_initial_states_on_the_same_attractor_give_the_same_result():
    p = RotorParams(omega=0.9, mu=0.2, gamma=0.05)
    res = []
    for start in ('backward', 'forward'):
        sim = Simulator(p, start, rtol=1e-11, atol=1e-13)
        sim.run_until(1500.0)
        last = sim.last_period
        res.append((last.tau_rel[0], last.r_mean[0], last.whirl_speed[0], last.period[0]))
    np.testing.assert_allclose(res[0], res[1], rtol=1e-7, atol=1e-8)


def test_events_alternate_stick_and_slip_in_stick_slip_and_samples_are_continuous():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    sim = Simulator(p, rtol=1e-10)
    sim.run_until(300.0)
    tr = sim.advance(20000, 0.002)
    kinds = tr.events.kind
    assert set(kinds) == {EventKind.STICK, EventKind.SLIP}
    assert np.all(kinds[1:] != kinds[:-1])
    # V_rel is exactly 0 while rolling and leaves 0 continuously (no jump at events).
    assert np.max(np.abs(np.diff(tr.vrel))) < 0.05
    assert np.all(np.diff(tr.tau) > 0)


def test_blocks_are_seamless_and_equal_one_long_run():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    one = simulate(p, 50.0, 0.01, rtol=1e-11, atol=1e-13)
    sim = Simulator(p, rtol=1e-11, atol=1e-13)
    parts = [sim.advance(500, 0.01) for _ in range(10)]
    x = np.concatenate([t.x for t in parts])
    tau = np.concatenate([t.tau for t in parts])
    np.testing.assert_allclose(tau, one.tau, atol=1e-12)
    np.testing.assert_allclose(x, one.x, atol=1e-8)


def test_parameter_change_keeps_the_physical_state():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    sim = Simulator(p)
    sim.run_until(100.0)
    before = sim.state.polar()
    if sim.mode == Mode.STICK:
        before = before[:3] + (-p.omega * p.rd / before[0],) + before[4:]
    sim.set_params(p.replace(omega=0.5, mu=0.3))
    after = sim.state.polar()
    np.testing.assert_allclose(after, before, rtol=1e-12, atol=1e-12)
    # V_rel jumps with the speed, so the orbit is now off Σ: in S1.
    assert sim.mode == Mode.SLIP_POS
    tr = sim.advance(100, 0.1)
    assert np.isfinite(tr.x).all()


def test_event_budget_raises_a_clear_error_instead_of_hanging():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    sim = Simulator(p, max_event_rate=0.0001)
    t0 = time.monotonic()
    with pytest.raises(FilippovError, match='event budget'):
        sim.run_until(1e6)
    assert time.monotonic() - t0 < 30.0


@pytest.mark.parametrize('params', [
    RotorParams(mu=0.0),
    RotorParams(omega=0.0),
    RotorParams(omega=1e-6),
    RotorParams(gamma=0.0, zeta=0.0),
    RotorParams(gamma=2.0),
])
def test_edge_parameters_end_in_a_result_or_a_clear_error_quickly(params):
    t0 = time.monotonic()
    try:
        tr = simulate(params, 500.0, 0.5)
        assert np.isfinite(tr.x).all()
        assert_modes_agree_with_states(tr, params)
    except FilippovError as err:
        assert 'integration stopped' in str(err)
    assert time.monotonic() - t0 < 30.0


def test_start_exactly_on_the_boundary_of_the_sliding_set():
    # A state on Σ with L_F1 H = 0 (grazing, on ∂Σs): the integrator must decide and go on.
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    r = 7.2  # where |L_F1 H − Ω² sin(θ − φ)| ≤ Ω², so the grazing point exists
    dphi = -p.omega * p.rd / r
    rest = -2 * p.zeta * r * dphi + p.gamma * r - p.mu * (r - p.r0)
    psi = math.asin(-rest / p.omega ** 2)
    x = (r, 0.0, 0.0, dphi, psi)
    assert an.lf1h(np.array(x), p) == pytest.approx(0.0, abs=1e-12)
    for mode in (Mode.STICK, Mode.SLIP_POS):
        tr = simulate(p, 100.0, 0.01, start=State(mode, x))
        assert np.isfinite(tr.x).all()
        assert_modes_agree_with_states(tr, p)


def test_no_step_contradicts_its_mode_over_a_regime_map_grid():
    # A coarse version of the Fig. 10 grid, sampled densely: no sample (hence no step end)
    # may lie outside its mode's region, and no orbit may diverge.
    for omega in np.linspace(0.03, 1.0, 16):
        for mu in np.linspace(0.01, 0.4, 10):
            p = RotorParams(omega=float(omega), mu=float(mu), gamma=0.05)
            for start in ('backward', 'forward'):
                sim = Simulator(p, start)
                tr = sim.run_until(300.0, 0.02)
                assert np.all(np.abs(tr.r) < 1e3)
                assert_modes_agree_with_states(tr, p)


def test_invalid_integrator_settings_are_refused():
    p = RotorParams()
    with pytest.raises(ValueError, match='rtol'):
        Simulator(p, rtol=0.0)
    with pytest.raises(ValueError, match='start'):
        Simulator(p, start='sideways')
    sim = Simulator(p)
    with pytest.raises(ValueError, match='n_samples'):
        sim.advance(-1, 0.1)
    with pytest.raises(ValueError, match='dt'):
        sim.advance(10, math.nan)


def test_rotor_angle_is_wrapped_to_its_half_open_range():
    from rotor_monitor.core.engine import _wrap_2pi
    two_pi = 2 * math.pi
    for a in (-1e-300, -5.7e-14, 0.0, two_pi * (1 - 1e-16), two_pi, 7 * two_pi - 1e-13,
              -3 * two_pi, 1e6 + 0.1):
        w = _wrap_2pi(a)
        assert 0.0 <= w < two_pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    tr = simulate(RotorParams(), 2000.0, 0.05)
    assert tr.theta.min() >= 0.0 and tr.theta.max() < two_pi


def test_a_speed_ramp_matches_the_reference_and_lands_on_the_target_speed():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    sim = Simulator(p, rtol=1e-12, atol=1e-14)
    tr = sim.advance(400, 0.1, omega_end=0.6)
    ref = simulate_reference(p, 40.0, 0.1, rtol=1e-12, atol=1e-14, alpha=0.2 / 40.0)
    np.testing.assert_allclose(tr.omega, 0.4 + 0.2 * tr.tau / 40.0, rtol=1e-12)
    np.testing.assert_allclose(tr.x, ref.x, atol=1e-9)
    np.testing.assert_allclose(tr.y, ref.y, atol=1e-9)
    np.testing.assert_array_equal(tr.mode, ref.mode)
    assert sim.params.omega == 0.6
    assert_modes_agree_with_states(tr, p, lie=False)


def test_a_slow_ramp_keeps_dry_whip_rolling_on_the_analytic_radius():
    # Without unbalance, above Ω_c, a slow run-up keeps the disk rolling (no slip event):
    # R follows the analytic rolling radius quasi-statically and V_rel stays exactly 0.
    # A stepwise speed change would knock the orbit off Σs at every step instead.
    p = RotorParams(omega=0.3, mu=0.3, gamma=0.05, unbalance=False)
    sim = Simulator(p, rtol=1e-11, atol=1e-13)
    sim.run_until(600.0)
    tr = sim.advance(20000, 0.1, omega_end=0.9)
    assert len(tr.events) == 0
    assert np.all(tr.mode == Mode.STICK)
    assert np.all(tr.vrel == 0.0)
    r_roll = an.rolling_radius(tr.omega, p.beta, p.r0, p.rd)
    np.testing.assert_allclose(tr.r, r_roll, rtol=2e-3)
    np.testing.assert_allclose(tr.dphi * tr.r, -tr.omega * p.rd, rtol=1e-12)


@pytest.mark.parametrize('rtol', [1e-9, 1e-12])
def test_the_exact_mean_radius_holds_through_free_flight_near_the_centre(rtol):
    # Intermittent rub with free flight: ∫R dτ is a quadrature of R = |z|, which has a
    # near-cusp close to the centre; it must match the trapezoid of dense samples.
    p = RotorParams(omega=0.45, mu=0.32, gamma=0.05)
    sim = Simulator(p, 'forward', rtol=rtol, atol=rtol * 1e-3)
    sim.run_until(3000.0)
    q0 = sim.cumulative()[0]
    tr = sim.run_until(3020.0, 1e-4)
    assert (tr.mode == Mode.FREE).mean() > 0.3
    r = np.append(tr.r, sim.state.polar()[0])
    t = np.append(tr.tau, sim.tau)
    assert sim.cumulative()[0] - q0 == pytest.approx(np.trapezoid(r, t), rel=1e-8)
