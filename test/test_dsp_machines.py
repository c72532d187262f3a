"""
The analysis on machines unlike the default one, against the core's exact runs.

Each case simulates one window with rotor_monitor.core (exact Filippov integration) at
the machine's sample rate and compares the estimate with the simulator's modes: regime,
τ_rel = share of samples in STICK mode, whirl = mean φ'.
"""

import math

import numpy as np
import pytest

from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.dsp import AnalyzerConfig, ProbePair, SlidingWindows, WindowAnalyzer
from rotor_monitor.dsp import WindowSpec
from rotor_monitor.dsp.runout import SlowRollCompensator

BASE = RotorParams(gamma=0.05)
FIG6 = BASE.replace(mu=0.2, omega=0.4)   # stick–slip, τ_rel ≈ 0.59
FIG5 = BASE.replace(mu=0.16, omega=0.8)  # short sticks, τ_rel ≈ 0.035
ROLL = BASE.replace(mu=0.2, omega=0.15)  # pure rolling
# (f_n [Hz], e [m], sample rate [Hz], window): 20, 100 and 400 samples per natural period
MACHINES = {'20spp': (200.0, 0.02e-3, 4000.0, 1024), '100spp': (100.0, 0.2e-3, 10000.0, 4096),
            '400spp': (30.0, 1e-3, 12000.0, 4096)}
RUNOUT = ((1, 0.02, 0.7, 2.6), (2, 0.01, -1.9, 0.4))  # (k, amp / clearance, phase x, y)

_cache = {}


def simulate(params, machine, n=None):
    """Exact run of one window (cached per case), after a 400 τ transient."""
    f_n, e, fs, win = MACHINES[machine]
    n = n or win
    key = (params, machine, n)
    if key not in _cache:
        h = MachineScale(f_n, e).omega2 / fs
        sim = Simulator(params, start='backward')
        sim.run_until(400.0)
        _cache[key] = sim.advance(n, h)
    return _cache[key]


def probes(tr, machine, pair, noise_frac=0.0, runout=False, seed=0):
    """Probe readings [m] of a run: displacement, optional runout and white noise."""
    f_n, e, fs, win = MACHINES[machine]
    px, py = pair.to_probes(e * tr.x, e * tr.y)
    clearance = BASE.r0 * e
    if runout:
        for k, amp, ax, ay in RUNOUT:
            px = px + amp * clearance * np.cos(k * tr.theta + ax)
            py = py + amp * clearance * np.cos(k * tr.theta + ay)
    rng = np.random.default_rng(seed)
    s = noise_frac * clearance
    return px + rng.normal(0, s, px.size), py + rng.normal(0, s, py.size)


def analyzer(params, machine, pair, runout=None):
    f_n, e, fs, win = MACHINES[machine]
    cfg = AnalyzerConfig(sample_rate_hz=fs, window=WindowSpec(win, 0.5, 'hann'), probes=pair,
                         scale=MachineScale(f_n, e), machine=params)
    return WindowAnalyzer(cfg, runout=runout)


def truth(tr, sl=slice(None)):
    """τ_rel and mean whirl φ' of the exact run."""
    return float(np.mean(tr.mode[sl] == Mode.STICK)), float(np.mean(tr.dphi[sl]))


ORTHO = ProbePair.from_degrees(0, 90)
MIRRORED = ProbePair.from_degrees(45, -45)
SKEWED = ProbePair.from_degrees(20, 100)


@pytest.mark.parametrize('machine', sorted(MACHINES))
@pytest.mark.parametrize('noise', [0.0, 0.005])
def test_stick_slip_on_every_sample_rate_range(machine, noise):
    """Fig. 6 stick–slip at 20, 100 and 400 samples per period, clean and noisy."""
    tr = simulate(FIG6, machine)
    res = analyzer(FIG6, machine, SKEWED).analyze(
        None, *probes(tr, machine, SKEWED, noise), tr.theta)
    tau, dphi = truth(tr)
    assert res.regime.regime == Regime.STICK_SLIP
    assert res.kinematics.stick_method == 'folded'
    assert res.kinematics.stick_fraction == pytest.approx(tau, abs=0.05)
    f_n = MACHINES[machine][0]
    assert res.kinematics.whirl_hz == pytest.approx(dphi * f_n, rel=0.01)
    # The true peak slip is above the window's detection limit, which it reports.
    peak = float(np.max(tr.vrel)) * MACHINES[machine][1] * MachineScale(f_n).omega2
    assert 0 < res.detection_limit_m_s < peak
    assert 0 < res.detection_limit_rel < 0.05


@pytest.mark.parametrize('machine', ['20spp', '400spp'])
def test_clean_data_is_at_least_as_right_as_noisy(machine):
    """Short sticks (τ_rel ≈ 0.035) on noise-free input are found, not refused or dropped."""
    tr = simulate(FIG5, machine)
    an = analyzer(FIG5, machine, ORTHO)
    clean = an.analyze(None, *probes(tr, machine, ORTHO), tr.theta)
    noisy = an.analyze(None, *probes(tr, machine, ORTHO, 0.005, seed=3), tr.theta)
    tau, _ = truth(tr)
    assert clean.kinematics.stick_method == 'folded'  # the steadiness test keeps clean data
    assert clean.regime.regime == Regime.STICK_SLIP == noisy.regime.regime
    err_clean = abs(clean.kinematics.stick_fraction - tau)
    err_noisy = abs(noisy.kinematics.stick_fraction - tau)
    assert err_clean <= 0.03
    assert err_clean <= err_noisy + 0.01


@pytest.mark.parametrize('pair', [ORTHO, MIRRORED, SKEWED], ids=['0/90', '45/-45', '20/100'])
def test_probe_layouts_agree(pair):
    """Mirrored and non-orthogonal probe pairs give the orthogonal pair's answer."""
    tr = simulate(FIG6, '100spp')
    res = analyzer(FIG6, '100spp', pair).analyze(
        None, *probes(tr, '100spp', pair, 0.005, seed=1), tr.theta)
    tau, dphi = truth(tr)
    assert res.regime.regime == Regime.STICK_SLIP
    assert res.kinematics.stick_fraction == pytest.approx(tau, abs=0.05)
    assert res.kinematics.whirl_hz == pytest.approx(dphi * 100.0, rel=0.01)
    assert res.kinematics.whirl_direction == 'backward'


def slow_roll_compensator(machine, pair):
    """Capture the runout at slow roll (Ω = 0.005) from noisy probes, keyphasor-locked."""
    f_n, e, fs, win = MACHINES[machine]
    p = BASE.replace(gamma=0.0, omega=0.005)
    h = MachineScale(f_n, e).omega2 / fs
    sim = Simulator(p, start='forward')
    n = int(math.ceil(2.2 * 2 * math.pi / 0.005 / h))
    tr = sim.advance(n, h)
    px, py = probes(tr, machine, pair, 0.005, runout=True, seed=5)
    comp = SlowRollCompensator((0.5 * 0.005 * f_n, 2 * 0.005 * f_n), harmonics=2,
                               revolutions=2.0)
    for s in range(0, n - win + 1, win):
        comp.capture(px[s:s + win], py[s:s + win], tr.theta[s:s + win], 0.005 * f_n)
    return comp


def test_runout_is_captured_and_compensated():
    """Slow-roll capture recovers the injected runout; compensated windows are right."""
    pair = MIRRORED
    comp = slow_roll_compensator('100spp', pair)
    assert comp.active
    clearance = BASE.r0 * 0.2e-3
    for k, (ax_, ay_) in enumerate(comp.vector_m):
        _, amp, phx, phy = RUNOUT[k]
        # Injected amp·cos(kθ + φ) = Re(amp e^{iφ} e^{ikθ}); the slow-roll response of
        # the shaft itself (~0.1 µm at Ω = 0.005) and noise are all that differ.
        assert abs(ax_ - amp * clearance * np.exp(1j * phx)) < 0.3e-6
        assert abs(ay_ - amp * clearance * np.exp(1j * phy)) < 0.3e-6
    tr = simulate(FIG6, '100spp')
    tau, _ = truth(tr)
    px, py = probes(tr, '100spp', pair, 0.001, runout=True, seed=2)
    res = analyzer(FIG6, '100spp', pair, runout=comp).analyze(None, px, py, tr.theta)
    assert res.runout.active and res.runout.source == 'captured'
    assert res.regime.regime == Regime.STICK_SLIP
    assert res.kinematics.stick_fraction == pytest.approx(tau, abs=0.05)


def test_pure_rolling_states_its_limit():
    """Rolling reads τ_rel = 1 and says which slips the window cannot exclude."""
    tr = simulate(ROLL, '400spp')
    res = analyzer(ROLL, '400spp', ORTHO).analyze(
        None, *probes(tr, '400spp', ORTHO, 0.002, seed=4), tr.theta)
    assert truth(tr)[0] == 1.0
    assert res.regime.regime == Regime.PURE_ROLLING
    assert res.kinematics.stick_fraction == 1.0
    assert 'cannot be excluded' in res.statement
    assert f'{res.detection_limit_m_s * 1e3:.2g} mm/s' in res.statement


@pytest.mark.parametrize('machine', ['20spp', '100spp'])
@pytest.mark.parametrize('gain', [-0.015, 0.015])
def test_probe_scale_error_within_the_tolerance(machine, gain):
    """
    Probes reading 1.5 % off their nominal scale: the sticks are still found, corrected.

    A common scale error g moves the sticks' V_rel plateau to −g Ω Rd (beyond the stick
    band); the plateau shows g, and without the tolerance the sticks are lost.
    """
    tr = simulate(FIG6, machine)
    px, py = probes(tr, machine, SKEWED, 0.005, seed=5)
    px, py = (1 + gain) * px, (1 + gain) * py
    tau, dphi = truth(tr)
    res = analyzer(FIG6, machine, SKEWED).analyze(None, px, py, tr.theta)
    assert res.regime.regime == Regime.STICK_SLIP
    assert res.kinematics.stick_fraction == pytest.approx(tau, abs=0.05)
    assert res.kinematics.scale_error == pytest.approx(gain, abs=0.003)
    assert res.kinematics.whirl_hz == pytest.approx(dphi * MACHINES[machine][0], rel=0.01)
    f_n, e, fs, win = MACHINES[machine]
    exact = WindowAnalyzer(AnalyzerConfig(
        sample_rate_hz=fs, window=WindowSpec(win, 0.5, 'hann'), probes=SKEWED,
        scale=MachineScale(f_n, e), machine=FIG6, scale_tolerance=0.0))
    blind = exact.analyze(None, px, py, tr.theta)
    assert not (blind.regime.regime == Regime.STICK_SLIP
                and abs(blind.kinematics.stick_fraction - tau) <= 0.05)


def test_rolling_with_a_scale_error_states_the_tolerance():
    """Rolling read through probes 1.5 % low: rolling, with slips up to 2 % ΩRd not excluded."""
    tr = simulate(ROLL, '400spp')
    px, py = probes(tr, '400spp', ORTHO, 0.002, seed=4)
    res = analyzer(ROLL, '400spp', ORTHO).analyze(None, 0.985 * px, 0.985 * py, tr.theta)
    assert res.regime.regime == Regime.PURE_ROLLING
    assert res.kinematics.scale_error == pytest.approx(-0.015, abs=0.002)
    assert res.detection_limit_rel >= 0.02
    assert 'cannot be excluded' in res.statement


@pytest.mark.parametrize('rate_hz', [1e3, 1.024e5, 1e7])
def test_epoch_nanosecond_stamps_at_any_rate(rate_hz):
    """Streams stamped in epoch ns keep an exact time base up to the top rate (1e7 Hz)."""
    n, block = 1024, 300
    an = WindowAnalyzer(AnalyzerConfig(sample_rate_hz=rate_hz, window=WindowSpec(n, 0.5)))
    sw = SlidingWindows(an.config.window, rate_hz)
    t0 = 1_750_000_000_123_456_789
    f = rate_hz / 50.0  # a forward whirl circle, 50 samples per turn
    results = []
    for b in range(8):
        k = np.arange(b * block, (b + 1) * block)
        stamp = t0 + int(round(b * block * 1e9 / rate_hz))
        z = 1e-4 * np.exp(2j * np.pi * f * k / rate_hz)
        for w in sw.push_block(stamp, np.arange(block) / rate_hz, z.real, z.imag,
                               np.mod(2 * np.pi * f * k / rate_hz, 2 * np.pi)):
            results.append((w, an.analyze_window(w)))
    assert sw.gaps == 0 and len(results) >= 3
    for i, (w, res) in enumerate(results):
        expected = t0 + int(round(i * (n // 2) * 1e9 / rate_hz))
        assert abs(res.stamp_ns - expected) <= 1
        assert res.kinematics.whirl_hz == pytest.approx(f, rel=1e-6)
    if rate_hz >= 1e6:
        # The same window as float epoch seconds cannot resolve the step.
        w = results[0][0]
        with pytest.raises(ValueError, match='not uniform'):
            an.analyze(w.t, w.probe_x, w.probe_y, w.phase)
