"""The engine's DOP853 step and error norm against scipy's, in every mode."""

import math

import numpy as np
import pytest
from rotor_monitor.core import engine as eng
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.state import param_vector
from scipy.integrate._ivp import rk as scipy_rk

MODES = (eng.MODE_FREE, eng.MODE_SLIP_POS, eng.MODE_SLIP_NEG, eng.MODE_STICK)


def _state(mode, rng):
    """Return a state of ``mode`` in its coordinates (Cartesian free, polar in contact)."""
    y = rng.normal(size=eng.NY)
    if mode == eng.MODE_FREE:
        y[:2] *= 0.5
    else:
        y[0] = 1.0 + abs(y[0]) * 0.1  # R > R0 = 1
    y[eng.Y_OMEGA] = 0.3 + abs(y[eng.Y_OMEGA])
    return y


def _cases():
    rng = np.random.default_rng(7)
    p = param_vector(RotorParams(omega=0.6, mu=0.2, gamma=0.05))
    for mode in MODES:
        for _ in range(5):
            yield mode, _state(mode, rng), float(10.0 ** rng.uniform(-4, -0.3)), p


def _fun(mode, p):
    def fun(_t, y):
        out = np.empty(eng.NY)
        eng.rhs(mode, np.ascontiguousarray(y), p, out)
        return out
    return fun


def _python_step(mode, y, h, p):
    """Run scipy's rk_step with its dot products as ascending sums of Python floats."""
    fun = _fun(mode, p)
    K = np.zeros((eng.N_STAGES + 1, eng.NY))
    K[0] = fun(0.0, y)
    for s in range(1, eng.N_STAGES + 1):
        coef = eng.A[s] if s < eng.N_STAGES else eng.B
        acc = [0.0] * eng.NY
        for j in range(s):
            for i in range(eng.NY):
                acc[i] += float(K[j, i]) * float(coef[j])
        ys = np.array([float(y[i]) + acc[i] * h for i in range(eng.NY)])
        if s < eng.N_STAGES:
            K[s] = fun(0.0, ys)
    K[-1] = fun(0.0, ys)
    return K, ys


@pytest.mark.parametrize('mode, y, h, p', list(_cases()))
def test_step_is_scipys_bit_for_bit(mode, y, h, p):
    K_ref, y_ref = _python_step(mode, y, h, p)
    work = np.zeros((40, eng.NY))
    K = work[:eng.N_STAGES_EXT]
    f = np.empty(eng.NY)
    eng.rhs(mode, y, p, f)
    ytmp, y_new, f_new = np.empty(eng.NY), np.empty(eng.NY), np.empty(eng.NY)
    eng._rk_step(mode, y, f, h, p, K, ytmp, y_new, f_new)
    np.testing.assert_array_equal(y_new, y_ref)
    np.testing.assert_array_equal(K[:eng.N_STAGES + 1], K_ref)
    np.testing.assert_array_equal(f_new, K_ref[-1])
    # scipy's own step (np.dot: another summation order) agrees to round-off.
    Ks = np.zeros((eng.N_STAGES + 1, eng.NY))
    ys, fs = scipy_rk.rk_step(_fun(mode, p), 0.0, y, f, h, eng.A[:eng.N_STAGES, :eng.N_STAGES],
                              eng.B, eng.C[:eng.N_STAGES], Ks)
    np.testing.assert_allclose(y_new, ys, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize('mode, y, h, p', list(_cases()))
def test_error_norm_is_scipys(mode, y, h, p):
    rtol, atol = 1e-10, 1e-12
    K, y_new = _python_step(mode, y, h, p)
    scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
    if mode == eng.MODE_FREE:  # the engine's one deliberate difference (see _error_norm)
        scale[5] = atol + abs(y_new[5] - y[5]) * rtol
    e5 = [0.0] * eng.NY
    e3 = [0.0] * eng.NY
    for j in range(eng.N_STAGES + 1):
        for i in range(eng.NY):
            e5[i] += float(K[j, i]) * float(eng.E5[j])
            e3[i] += float(K[j, i]) * float(eng.E3[j])
    n5 = sum((e5[i] / scale[i]) ** 2 for i in range(eng.NY))
    n3 = sum((e3[i] / scale[i]) ** 2 for i in range(eng.NY))
    expected = abs(h) * n5 / math.sqrt((n5 + 0.01 * n3) * eng.NY)
    got = eng._error_norm(mode, np.ascontiguousarray(K), h, y, y_new, rtol, atol)
    assert got == expected
    # The sums are scipy's np.dot products in another order: equal to round-off (the
    # error coefficients sum to zero, so the bound is relative to sum |K E|, not to it).
    for mine, coef in ((e5, eng.E5), (e3, eng.E3)):
        bound = 16 * np.finfo(float).eps * (np.abs(K).T @ np.abs(coef))
        assert np.all(np.abs(np.array(mine) - np.dot(K.T, coef)) <= bound)
