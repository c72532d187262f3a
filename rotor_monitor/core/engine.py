"""
Compiled event-driven integrator of the Filippov rotor/stator system.

One numba function, :func:`run`, holds the whole loop: DOP853 steps with scipy's error
control, located events (contact, separation, reaching Σ, leaving Σs), the Filippov
crossing-or-sliding decision, Utkin's equivalent flow on Σs, sampling from the 7th-order
dense output and exact per-period statistics.  Nothing is allocated per step.

State vector (``NY`` = 8 components), by mode:

* FREE (R < R0): ``(X, Y, X', Y', θ, ∫R dτ, ∫V_rel dτ, Ω)``, Cartesian so that R = 0 is
  regular;
* SLIP_POS / SLIP_NEG / STICK: ``(R, R', φ, φ', θ, ∫R dτ, ∫V_rel dτ, Ω)``, the polar form
  of docs/model.md (R ≥ R0 > 0 there).

The speed Ω is a state with Ω' = α (``P_ALPHA``), so a linear run-up or coast-down is
integrated exactly: θ' = Ω, the unbalance forcing is (Ω² − iΩ') e^{iθ} (the Ω' term is
the tangential inertia of the eccentric mass), V_rel = Ω Rd + φ' R, and on Σs
φ' = −Ω Rd / R follows the speed.  With α = 0 this is the model of docs/model.md.

The two quadratures give exact period means of R and of V_rel (over the contact time).
On Σs φ' is not integrated but set to −Ω Rd / R after every step, so H = Ω Rd + R φ' is
zero to round-off and cannot drift.

The DOP853 tableau, error estimate and dense output are those of
``scipy.integrate.DOP853`` (same coefficients, same formulas); the step-size control of
accepted steps is a PI controller (scipy's is a plain one), which avoids most of the
rejected steps scipy's controller makes on this system.  The plain-scipy reference in
:mod:`rotor_monitor.core.reference` therefore takes other steps; both are compared at
tight tolerances.
"""

from __future__ import annotations

import importlib.util
import math
import os

import numba as nb
import numpy as np


def _load_dop853_coefficients():
    """
    Return scipy's DOP853 tableau module without importing scipy.integrate.

    The module holds only numpy arrays, but importing it through its package loads all of
    scipy.integrate (about 1.5 s); loading the file by itself costs nothing.  If scipy's
    layout ever changes, the ordinary import is the fallback.
    """
    spec = importlib.util.find_spec('scipy')
    path = os.path.join(os.path.dirname(spec.origin), 'integrate', '_ivp',
                        'dop853_coefficients.py') if spec and spec.origin else ''
    if os.path.isfile(path):
        fspec = importlib.util.spec_from_file_location('_rotor_monitor_dop853', path)
        mod = importlib.util.module_from_spec(fspec)
        fspec.loader.exec_module(mod)
        return mod
    from scipy.integrate._ivp import dop853_coefficients  # pragma: no cover
    return dop853_coefficients  # pragma: no cover


_dop = _load_dop853_coefficients()

NY = 8
# Parameter vector layout (P_UNB: 1 with unbalance, 0 without; P_ALPHA: dΩ/dτ).
P_BETA, P_ZETA, P_GAMMA, P_MU, P_R0, P_RD, P_UNB, P_ALPHA = range(8)
NP = 8
Y_OMEGA = 7

MODE_FREE, MODE_SLIP_POS, MODE_SLIP_NEG, MODE_STICK = 0, 1, 2, 3
EV_CONTACT, EV_SEPARATION, EV_CROSSING, EV_STICK, EV_SLIP = 0, 1, 2, 3, 4

# Sample columns.
S_TAU, S_X, S_Y, S_R, S_DR, S_PHI, S_DPHI, S_THETA, S_VREL, S_MODE, S_OMEGA = range(11)
NS = 11
# Event columns: time, kind, mode after, X, Y.
NE = 5

# Period-tracker state (persists across calls; see _tracker_* below).
(T_HAS_REF, T_PSI_REF, T_T0, T_STICK, T_CONTACT, T_NCROSS, T_NSEP, T_NSTICK, T_NSLIP,
 T_Q5, T_Q6, T_PHI0, T_RMIN, T_RMAX, T_PHI_CONT, T_PHI_RAW, T_Q5OFF,
 T_Q6OFF) = range(18)
NT = 18
# Period record columns.
(PR_TEND, PR_T, PR_TAU_REL, PR_CONTACT, PR_NCROSS, PR_NSEP, PR_NSTICK, PR_NSLIP,
 PR_RMEAN, PR_RMIN, PR_RMAX, PR_DPHI, PR_VREL) = range(13)
NPR = 13

# Counters / results.
(C_STATUS, C_NSTEP, C_NREJ, C_NFEV, C_NEVENT, C_NPERIOD, C_NSAMPLE, C_NRECOVER,
 C_H, C_T, C_MODE, C_ZENO, C_NGRAZE, C_NSECTION, C_NDENSE_EVENT, C_NDENSE_PROBE,
 C_NDENSE_RECORD) = range(17)
NC = 17
# Extremum records of R: time, R, ψ, φ', mode, the two quadratures, φ, +1 max / −1 min.
SE_T, SE_R, SE_PSI, SE_DPHI, SE_MODE, SE_Q5, SE_Q6, SE_PHI, SE_KIND = range(9)
NSE = 9

STATUS_OK, STATUS_EVENT_BUDGET, STATUS_ZENO, STATUS_STEP_TOO_SMALL, STATUS_DIVERGED, \
    STATUS_PERIOD_BUFFER = range(6)

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0
#: PI controller of accepted steps: factor = SAFETY err^PI_EXPONENT err_prev^PI_MEMORY
#: (Hairer's DOPRI form with β = 0.02; ERR_FLOOR keeps a zero estimate finite).
PI_BETA = 0.02
PI_EXPONENT = -(1.0 / 8.0 - 0.75 * PI_BETA)
PI_MEMORY = PI_BETA
ERR_FLOOR = 1e-4

A = np.ascontiguousarray(_dop.A, dtype=np.float64)
B = np.ascontiguousarray(_dop.B, dtype=np.float64)
C = np.ascontiguousarray(_dop.C, dtype=np.float64)
E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)
D = np.ascontiguousarray(_dop.D, dtype=np.float64)
N_STAGES = _dop.N_STAGES            # 12
N_STAGES_EXT = _dop.N_STAGES_EXTENDED  # 16
N_DENSE = _dop.INTERPOLATOR_POWER   # 7

TWO_PI = 2.0 * math.pi
#: Fractions of a step probed for a start-on-surface orbit that left and came back.
SCAN = np.array([1e-6, 1e-4, 1e-2, 0.1, 0.3, 0.5, 0.7, 0.9])
#: Event-function values up to this are "on the surface" (round-off of H = Ω Rd + R φ',
#: R − R0 and the Lie derivatives, whose scales are 0.1 to 20 here).
G_FLOOR = 1e-10
#: Fractions of a step where a turning event function is probed on the dense output.
PROBE = np.array([0.2, 0.4, 0.6, 0.8])
#: The cubic Hermite's derivative basis functions lie in [0, 4/27] and [−4/27, 0], so on a
#: step it stays above min(g0, g1) − 4/27 (max(−g0' h, 0) + max(g1' h, 0)); where that bound
#: clears HERMITE_MARGIN min(g0, g1) (half of it, and a margin for round-off) the cubic's
#: minimum need not be found: the probe it decides would not be made.
HERMITE_DIP = 4.0 / 27.0
HERMITE_MARGIN = 0.5 + 1e-9
#: Relative inset of R from R0 after contact/separation, so that the new mode's event
#: function starts strictly positive (a few ulps; physically nothing).
R_INSET = 1e-15
#: 10 ulp of t is at most 10 × 2^-52 |t| (normal t; 10 × 2^-1074 below): a bound above it.
MIN_STEP_BOUND = 2.3e-15
_jit = nb.njit(cache=True, fastmath=False, nogil=True)
#: For the small helpers of the event and root searches and of the per-step bookkeeping:
#: numba inlines them into their callers.  LLVM does not inline them across numba's
#: function boundaries, and a call passes every array as its seven or nine fields (a
#: root-search evaluation called three functions with some 100 words of arguments for a
#: few dozen flops).  The arithmetic is the same, so the results are too.
_jit_inline = nb.njit(cache=True, fastmath=False, nogil=True, inline='always')


@_jit
def rhs(mode, y, p, out):
    """Evaluate the vector field of ``mode`` at ``y`` into ``out``."""
    beta, zeta, gamma, mu = p[P_BETA], p[P_ZETA], p[P_GAMMA], p[P_MU]
    r0, rd, alpha = p[P_R0], p[P_RD], p[P_ALPHA]
    om = y[Y_OMEGA]
    f2 = p[P_UNB] * om * om     # Ω² of the unbalance forcing (Ω² − iΩ') e^{iθ}
    fa = p[P_UNB] * alpha       # Ω'
    th = y[4]
    out[4] = om
    out[Y_OMEGA] = alpha
    if mode == MODE_FREE:
        x, yy, u, v = y[0], y[1], y[2], y[3]
        c, s = math.cos(th), math.sin(th)
        out[0] = u
        out[1] = v
        out[2] = f2 * c + fa * s - 2.0 * zeta * u - beta * x - gamma * yy
        out[3] = f2 * s - fa * c - 2.0 * zeta * v - beta * yy + gamma * x
        out[5] = math.sqrt(x * x + yy * yy)
        out[6] = 0.0
        return
    r, dr, phi = y[0], y[1], y[2]
    if mode == MODE_STICK:
        dphi = -om * rd / r
    else:
        dphi = y[3]
    c = math.cos(th - phi)
    s = math.sin(th - phi)
    out[0] = dr
    out[1] = f2 * c + fa * s - 2.0 * zeta * dr - (beta + 1.0) * r + r * dphi * dphi + r0
    out[2] = dphi
    if mode == MODE_STICK:
        # Utkin's equivalent flow Fs: keeps R φ' = −Ω Rd (also while Ω changes).
        out[3] = -alpha * rd / r - dr * dphi / r
    else:
        sgn = 1.0 if mode == MODE_SLIP_POS else -1.0
        out[3] = ((f2 * s - fa * c) / r - 2.0 * zeta * dphi - 2.0 * dr * dphi / r + gamma
                  - sgn * mu * (1.0 - r0 / r))
    out[5] = r
    out[6] = om * rd + r * dphi


#: rhs inlined into the dense output's three extra stages (the engine prepares the dense
#: output on a third of its steps); DOP853's twelve stages keep the call.
_rhs_inline = _jit_inline(rhs.py_func)


@_jit
def _lie_cs(y, p, c, s):
    """(L_F1 H, L_F2 H) given c, s = cos, sin(θ − φ) at the state."""
    r, dr, dphi, om = y[0], y[1], y[3], y[Y_OMEGA]
    alpha = p[P_ALPHA]
    ft = p[P_UNB] * (om * om * s - alpha * c)
    base = (ft - 2.0 * p[P_ZETA] * r * dphi - dr * dphi + p[P_GAMMA] * r
            + alpha * p[P_RD])
    fric = p[P_MU] * (r - p[P_R0])
    return base - fric, base + fric


@_jit
def lie(y, p):
    """Return (L_F1 H, L_F2 H) at a polar contact state (with Ω' = α: + α Rd)."""
    d = y[4] - y[2]
    return _lie_cs(y, p, math.cos(d), math.sin(d))


@_jit
def n_events(mode):
    """Return the number of terminal event functions of a mode."""
    if mode == MODE_FREE:
        return 1
    if mode == MODE_STICK:
        return 3
    return 2


@_jit
def event_values(mode, y, p, g):
    """Event functions of ``mode``: all are > 0 while the state agrees with the mode."""
    r0 = p[P_R0]
    if mode == MODE_FREE:
        g[0] = r0 - math.sqrt(y[0] * y[0] + y[1] * y[1])
        return
    g[0] = y[0] - r0
    if mode == MODE_STICK:
        l1, l2 = lie(y, p)
        g[1] = -l1
        g[2] = l2
        return
    h = y[Y_OMEGA] * p[P_RD] + y[0] * y[3]
    g[1] = h if mode == MODE_SLIP_POS else -h


@_jit_inline
def event_rates(mode, y, f, p, gd):
    """Time derivatives ġ = ∇g · f of the event functions at y, f = y'."""
    if mode == MODE_FREE:
        r = math.sqrt(y[0] * y[0] + y[1] * y[1])
        gd[0] = -(y[0] * y[2] + y[1] * y[3]) / r if r > 0.0 else 0.0
        return
    gd[0] = f[0]
    if mode == MODE_STICK:
        d = y[4] - y[2]
        _stick_rates(y, f, p, math.cos(d), math.sin(d), gd)
        return
    hd = p[P_RD] * f[Y_OMEGA] + y[3] * f[0] + y[0] * f[3]
    gd[1] = hd if mode == MODE_SLIP_POS else -hd


@_jit
def _stick_rates(y, f, p, c, s, gd):
    """Rates of −L_F1 H and L_F2 H on Σs given c, s = cos, sin(θ − φ)."""
    om = y[Y_OMEGA]
    x1, x2, x4 = y[0], y[1], -om * p[P_RD] / y[0]
    alpha = p[P_ALPHA]
    # ∂L_F1 H/∂θ = −∂/∂φ = the radial forcing; ∂/∂Ω from the Ω² of the forcing.
    fr = p[P_UNB] * (om * om * c + alpha * s)
    dl1 = ((-2.0 * p[P_ZETA] * x4 + p[P_GAMMA] - p[P_MU]) * f[0] - x4 * f[1] - fr * f[2]
           + (-2.0 * p[P_ZETA] * x1 - x2) * f[3] + fr * f[4]
           + 2.0 * p[P_UNB] * om * s * f[Y_OMEGA])
    gd[1] = -dl1
    gd[2] = dl1 + 2.0 * p[P_MU] * f[0]


@_jit_inline
def event_values_rates(mode, y, f, p, g, gd):
    """:func:`event_values` and :func:`event_rates` at once (one cos/sin on Σs)."""
    if mode != MODE_STICK:
        event_values(mode, y, p, g)
        event_rates(mode, y, f, p, gd)
        return
    d = y[4] - y[2]
    c, s = math.cos(d), math.sin(d)
    g[0] = y[0] - p[P_R0]
    l1, l2 = _lie_cs(y, p, c, s)
    g[1] = -l1
    g[2] = l2
    gd[0] = f[0]
    _stick_rates(y, f, p, c, s, gd)


@_jit_inline
def _hermite_min(g0, g1, d0, d1):
    """Minimum over s ∈ [0, 1] of the cubic Hermite interpolant and where it is."""
    a = 6.0 * g0 + 3.0 * d0 - 6.0 * g1 + 3.0 * d1
    b = -6.0 * g0 - 4.0 * d0 + 6.0 * g1 - 2.0 * d1
    c = d0
    best_s = 0.0
    best = g0
    if g1 < best:
        best, best_s = g1, 1.0
    r1 = -1.0
    r2 = -1.0
    if abs(a) < 1e-300:
        if abs(b) > 1e-300:
            r1 = -c / b
    else:
        disc = b * b - 4.0 * a * c
        if disc >= 0.0:
            sq = math.sqrt(disc)
            r1 = (-b - sq) / (2.0 * a)
            r2 = (-b + sq) / (2.0 * a)
    for k in range(2):
        s = r1 if k == 0 else r2
        if 0.0 < s < 1.0:
            s2 = s * s
            s3 = s2 * s
            v = ((2 * s3 - 3 * s2 + 1) * g0 + (s3 - 2 * s2 + s) * d0 + (-2 * s3 + 3 * s2) * g1
                 + (s3 - s2) * d1)
            if v < best:
                best, best_s = v, s
    return best, best_s


@_jit
def polar_of(y, out):
    """Polar (R, R', φ, φ') of a Cartesian free-flight state; θ and quadratures copied."""
    x, yy, u, v = y[0], y[1], y[2], y[3]
    r = math.sqrt(x * x + yy * yy)
    out[0] = r
    if r > 0.0:
        out[1] = (x * u + yy * v) / r
        out[2] = math.atan2(yy, x)
        out[3] = (x * v - yy * u) / (r * r)
    else:
        out[1] = math.sqrt(u * u + v * v)
        out[2] = math.atan2(v, u)
        out[3] = 0.0
    for i in range(4, NY):
        out[i] = y[i]


@_jit
def cartesian_of(y, out):
    """Cartesian (X, Y, X', Y') of a polar contact state; θ and quadratures copied."""
    r, dr, phi, dphi = y[0], y[1], y[2], y[3]
    c, s = math.cos(phi), math.sin(phi)
    out[0] = r * c
    out[1] = r * s
    out[2] = dr * c - r * dphi * s
    out[3] = dr * s + r * dphi * c
    for i in range(4, NY):
        out[i] = y[i]


@_jit
def decide_on_sigma(y, p, came_from):
    """
    Filippov decision at a state on Σ (H = 0): the mode to continue in and the event.

    ``came_from`` is the slip mode the orbit arrived in, or STICK for a state placed on Σ
    by an initial condition.  An orbit that arrived from S1 had H' = L_F1 H ≤ 0, so a
    computed L_F1 H ≥ 0 there is round-off at a tangency and is taken as 0 (and alike for
    S2); this keeps the decision from sending the orbit back where it came from, which
    would repeat the same event forever.  Returns (mode, event kind or -1 for none).
    """
    l1, l2 = lie(y, p)
    if came_from == MODE_SLIP_POS:
        if l2 > 0.0:
            return MODE_STICK, EV_STICK
        return MODE_SLIP_NEG, EV_CROSSING
    if came_from == MODE_SLIP_NEG:
        if l1 < 0.0:
            return MODE_STICK, EV_STICK
        return MODE_SLIP_POS, EV_CROSSING
    if l1 < 0.0 < l2:
        return MODE_STICK, EV_STICK
    if l2 <= 0.0 and l1 < 0.0:
        return MODE_SLIP_NEG, -1
    return MODE_SLIP_POS, -1


@_jit
def mode_for_contact_state(y, p):
    """Slip/stick mode of a polar contact state from the sign of H (Σ: Filippov rule)."""
    h = y[Y_OMEGA] * p[P_RD] + y[0] * y[3]
    if h > 0.0:
        return MODE_SLIP_POS
    if h < 0.0:
        return MODE_SLIP_NEG
    m, _ = decide_on_sigma(y, p, MODE_STICK)
    return m


@_jit_inline
def _stage_sums(K, coef, n):
    """
    Return Σ_{j<n} coef[j] K[j, i] for the NY = 8 components i, in eight accumulators.

    Each component is summed in scipy's order (j ascending), so the result is bit for bit
    scipy's; the eight independent chains of additions overlap, where a loop over the
    components with the sum inside waits on one chain at a time (the dense output: 450
    against 320 ns a call; the step and its error norm: 38.1 against 34.3 µs of the
    engine per whirl period in bench_core).
    """
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
    for j in range(n):
        c = coef[j]
        kj = K[j]
        a0 += kj[0] * c
        a1 += kj[1] * c
        a2 += kj[2] * c
        a3 += kj[3] * c
        a4 += kj[4] * c
        a5 += kj[5] * c
        a6 += kj[6] * c
        a7 += kj[7] * c
    return a0, a1, a2, a3, a4, a5, a6, a7


@_jit_inline
def _stage_state(out, y, h, K, coef, n):
    """Write y + h Σ_{j<n} coef[j] K[j] to ``out`` (a stage's argument, or the new state)."""
    a0, a1, a2, a3, a4, a5, a6, a7 = _stage_sums(K, coef, n)
    out[0] = y[0] + a0 * h
    out[1] = y[1] + a1 * h
    out[2] = y[2] + a2 * h
    out[3] = y[3] + a3 * h
    out[4] = y[4] + a4 * h
    out[5] = y[5] + a5 * h
    out[6] = y[6] + a6 * h
    out[7] = y[7] + a7 * h


@_jit
def _rk_step(mode, y, f, h, p, K, ytmp, y_new, f_new):
    """One DOP853 step (scipy's rk_step; sums as :func:`_stage_sums`): K[0..12], y_new, f_new."""
    for i in range(NY):
        K[0, i] = f[i]
    for s in range(1, N_STAGES):
        _stage_state(ytmp, y, h, K, A[s], s)
        rhs(mode, ytmp, p, K[s])
    _stage_state(y_new, y, h, K, B, N_STAGES)
    rhs(mode, y_new, p, f_new)
    for i in range(NY):
        K[N_STAGES, i] = f_new[i]


@_jit
def _error_norm(mode, K, h, y, y_new, rtol, atol):
    """
    Return scipy's DOP853 error norm, except for ∫R dτ in free flight.

    That quadrature is scaled by its increment over the step, not by its running total:
    R = |z| has a near-cusp where the orbit passes close to the centre, and a scale that
    grows with the total would let its error through unchecked (1e-4 of ∫R per cycle).
    The two estimates' sums over the stages are :func:`_stage_sums`.
    """
    e5 = 0.0
    e3 = 0.0
    for which in range(2):
        sums = _stage_sums(K, E5 if which == 0 else E3, N_STAGES + 1)
        acc = 0.0
        for i in range(NY):
            a = sums[i]
            if i == 5 and mode == MODE_FREE:
                sc = atol + abs(y_new[i] - y[i]) * rtol
            else:
                sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
            a /= sc
            acc += a * a
        if which == 0:
            e5 = acc
        else:
            e3 = acc
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * NY)


@_jit
def _dense_prepare(mode, t_old, y_old, h, y_new, f_new, p, K, ytmp, F):
    """
    Extra stages and interpolation coefficients of DOP853's dense output.

    The sums over the stages are :func:`_stage_sums` (bit for bit scipy's).  The engine
    prepares the dense output on a third of its steps.
    """
    for s in range(N_STAGES + 1, N_STAGES_EXT):
        _stage_state(ytmp, y_old, h, K, A[s], s)
        _rhs_inline(mode, ytmp, p, K[s])
    for i in range(NY):
        dy = y_new[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (f_new[i] + K[0, i])
    for k in range(N_DENSE - 3):
        a0, a1, a2, a3, a4, a5, a6, a7 = _stage_sums(K, D[k], N_STAGES_EXT)
        fk = F[3 + k]
        fk[0] = h * a0
        fk[1] = h * a1
        fk[2] = h * a2
        fk[3] = h * a3
        fk[4] = h * a4
        fk[5] = h * a5
        fk[6] = h * a6
        fk[7] = h * a7


@_jit
def _dense_comp(x, i, y_old, F):
    """Component i of the dense output at the step fraction x."""
    acc = 0.0
    for k in range(N_DENSE):
        acc += F[N_DENSE - 1 - k, i]
        if k % 2 == 0:
            acc *= x
        else:
            acc *= 1.0 - x
    return acc + y_old[i]


@_jit_inline
def _dense_eval(t, t_old, h, y_old, F, out):
    x = (t - t_old) / h
    for i in range(y_old.shape[0]):
        out[i] = _dense_comp(x, i, y_old, F)


@_jit_inline
def _g_at(idx, mode, t, t_old, h, y_old, F, p, ytmp, g):
    """
    Event function ``idx`` at t on the dense output.

    Only the components the mode's event functions read are evaluated (the others of
    ``ytmp`` are left stale): a root search calls this a dozen times per event.
    """
    x = (t - t_old) / h
    ytmp[0] = _dense_comp(x, 0, y_old, F)
    if idx == 0 and mode != MODE_FREE:
        return ytmp[0] - p[P_R0]  # R − R0, as event_values has it (no Lie derivatives)
    if mode == MODE_FREE:
        ytmp[1] = _dense_comp(x, 1, y_old, F)
    elif mode == MODE_STICK:
        ytmp[1] = _dense_comp(x, 1, y_old, F)
        ytmp[2] = _dense_comp(x, 2, y_old, F)
        ytmp[4] = _dense_comp(x, 4, y_old, F)
        ytmp[Y_OMEGA] = _dense_comp(x, Y_OMEGA, y_old, F)
        ytmp[3] = -ytmp[Y_OMEGA] * p[P_RD] / ytmp[0]
    else:
        ytmp[3] = _dense_comp(x, 3, y_old, F)
        ytmp[Y_OMEGA] = _dense_comp(x, Y_OMEGA, y_old, F)
    event_values(mode, ytmp, p, g)
    return g[idx]


#: What :func:`_bracket_root` finds: an event function, an extremum of R, a period end.
ROOT_EVENT, ROOT_EXTREMUM, ROOT_PERIOD = 0, 1, 2


@_jit_inline
def _root_value(what, idx, mode, t, t_old, h, y_old, F, p, tr, sign, target, ytmp, g):
    """Value at t on the dense output of the function :func:`_bracket_root` brackets."""
    if what == ROOT_EVENT:
        return _g_at(idx, mode, t, t_old, h, y_old, F, p, ytmp, g)
    # Only the components R' and ψ read (the others of ytmp are left stale).
    x = (t - t_old) / h
    if mode == MODE_FREE:
        ytmp[0] = _dense_comp(x, 0, y_old, F)
        ytmp[1] = _dense_comp(x, 1, y_old, F)
    if what == ROOT_EXTREMUM:
        if mode == MODE_FREE:
            ytmp[2] = _dense_comp(x, 2, y_old, F)
            ytmp[3] = _dense_comp(x, 3, y_old, F)
        else:
            ytmp[1] = _dense_comp(x, 1, y_old, F)
        return sign * _dradius(mode, ytmp)
    if mode != MODE_FREE:
        ytmp[2] = _dense_comp(x, 2, y_old, F)
    ytmp[4] = _dense_comp(x, 4, y_old, F)
    return -sign * (_psi_at(tr, mode, ytmp) - target)


@_jit
def _bracket_root(what, idx, mode, lo, hi, flo, fhi, sign, target, t_old, h, y_old, F, p,
                  tr, ytmp, g):
    """
    Root in [lo, hi] (flo > 0 ≥ fhi) of an event function, of ±R' or of ψ − target.

    Illinois (modified regula falsi) on the dense output: bracketed, superlinear, a dozen
    evaluations where bisection to the same 4 ulp needs forty.  Returns the bracket end
    where the function has already switched (≤ 0), so that the state handed on is on or a
    round-off past the surface, extremum or period end.
    """
    side = 0
    for _ in range(200):
        if fhi == 0.0:
            break
        t = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < t < hi):
            t = 0.5 * (lo + hi)
        ft = _root_value(what, idx, mode, t, t_old, h, y_old, F, p, tr, sign, target, ytmp, g)
        if ft <= 0.0:
            hi, fhi = t, ft
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = t, ft
            if side == 1:
                fhi *= 0.5
            side = 1
        if hi - lo <= 4.0 * 2.220446049250313e-16 * abs(hi) + 1e-300:
            break
    return hi


@_jit
def _dense_comp_rate(x, i, y_old, F):
    """Component i of the dense output at the step fraction x and its rate d/dx."""
    acc = 0.0
    dacc = 0.0
    for k in range(N_DENSE):
        acc += F[N_DENSE - 1 - k, i]
        if k % 2 == 0:
            dacc = dacc * x + acc
            acc *= x
        else:
            dacc = dacc * (1.0 - x) - acc
            acc *= 1.0 - x
    return acc + y_old[i], dacc


@_jit
def _component_root(i, lo, hi, flo, fhi, sign, t_old, h, y_old, F):
    """
    Root in [lo, hi] (flo > 0 ≥ fhi) of ``sign`` × component i of the dense output.

    Newton's method on the dense polynomial, kept inside the bracket (bisection where a
    step would leave it), until a step is below 4 ulp: 3 evaluations on average from the
    secant start where the Illinois search of :func:`_bracket_root` needs 9 (on the
    benchmark case of benchmarks/bench_core.py).
    Used for the extrema of R in contact (R' is component 1 there).
    """
    t = (lo * fhi - hi * flo) / (fhi - flo)
    if not (lo < t < hi):
        t = 0.5 * (lo + hi)
    for _ in range(100):
        v, dv = _dense_comp_rate((t - t_old) / h, i, y_old, F)
        fv = sign * v
        if fv <= 0.0:
            hi = t
            if fv == 0.0:
                return t
        else:
            lo = t
        dfv = sign * dv / h
        tn = t - fv / dfv if dfv != 0.0 else 0.5 * (lo + hi)
        if not (lo <= tn <= hi):
            tn = 0.5 * (lo + hi)
        tol = 4.0 * 2.220446049250313e-16 * abs(t) + 1e-300
        if abs(tn - t) <= tol or hi - lo <= tol:
            return tn
        t = tn
    return t


@_jit_inline
def _find_root(idx, mode, lo, hi, flo, fhi, t_old, h, y_old, F, p, ytmp, g):
    """Root of event function ``idx`` on the dense output in [lo, hi] (flo > 0 ≥ fhi)."""
    return _bracket_root(ROOT_EVENT, idx, mode, lo, hi, flo, fhi, 1.0, 0.0, t_old, h, y_old,
                         F, p, g, ytmp, g)


@_jit
def _wrap_pi(a):
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@_jit
def _wrap_2pi(a):
    """Wrap an angle to [0, 2π); the floor formula alone can round to −1e-14 or 2π."""
    w = a - TWO_PI * math.floor(a / TWO_PI)
    if w < 0.0:
        w += TWO_PI
    if w >= TWO_PI:
        w -= TWO_PI
    if w < 0.0:
        w = 0.0
    return w


@_jit
def _phi_raw(mode, y):
    if mode == MODE_FREE:
        return math.atan2(y[1], y[0])
    return y[2]


@_jit
def _radius(mode, y):
    if mode == MODE_FREE:
        return math.sqrt(y[0] * y[0] + y[1] * y[1])
    return y[0]


@_jit
def _dradius(mode, y):
    if mode == MODE_FREE:
        r = math.sqrt(y[0] * y[0] + y[1] * y[1])
        if r == 0.0:
            return 0.0
        return (y[0] * y[2] + y[1] * y[3]) / r
    return y[1]


@_jit
def _write_sample(mode, t, y, p, out):
    out[S_TAU] = t
    if mode == MODE_FREE:
        x, yy, u, v = y[0], y[1], y[2], y[3]
        r = math.sqrt(x * x + yy * yy)
        out[S_X] = x
        out[S_Y] = yy
        out[S_R] = r
        if r > 0.0:
            out[S_DR] = (x * u + yy * v) / r
            out[S_DPHI] = (x * v - yy * u) / (r * r)
        else:
            out[S_DR] = 0.0
            out[S_DPHI] = 0.0
        out[S_PHI] = math.atan2(yy, x)
        out[S_VREL] = y[Y_OMEGA] * p[P_RD] + r * out[S_DPHI]
    else:
        r, phi = y[0], y[2]
        dphi = -y[Y_OMEGA] * p[P_RD] / r if mode == MODE_STICK else y[3]
        out[S_X] = r * math.cos(phi)
        out[S_Y] = r * math.sin(phi)
        out[S_R] = r
        out[S_DR] = y[1]
        out[S_PHI] = _wrap_pi(phi)
        out[S_DPHI] = dphi
        out[S_VREL] = 0.0 if mode == MODE_STICK else y[Y_OMEGA] * p[P_RD] + r * dphi
    out[S_THETA] = _wrap_2pi(y[4])
    out[S_MODE] = mode
    out[S_OMEGA] = y[Y_OMEGA]


@_jit
def _tracker_start(tr, t, mode, y):
    """Start a new relative-angle period at time t (state y)."""
    tr[T_HAS_REF] = 1.0
    tr[T_PSI_REF] = y[4] - tr[T_PHI_CONT]
    tr[T_T0] = t
    tr[T_STICK] = 0.0
    tr[T_CONTACT] = 0.0
    tr[T_NCROSS] = 0.0
    tr[T_NSEP] = 0.0
    tr[T_NSTICK] = 0.0
    tr[T_NSLIP] = 0.0
    tr[T_Q5] = y[5]
    tr[T_Q6] = y[6]
    tr[T_PHI0] = tr[T_PHI_CONT]
    r = _radius(mode, y)
    tr[T_RMIN] = r
    tr[T_RMAX] = r


@_jit
def _tracker_time(tr, mode, dt):
    if mode == MODE_STICK:
        tr[T_STICK] += dt
    if mode != MODE_FREE:
        tr[T_CONTACT] += dt


@_jit
def _tracker_radius(tr, r):
    if r < tr[T_RMIN]:
        tr[T_RMIN] = r
    if r > tr[T_RMAX]:
        tr[T_RMAX] = r


@_jit
def _psi_at(tr, mode, y):
    """Relative angle ψ = θ − φ with φ continued from the tracker's last raw angle."""
    return y[4] - (tr[T_PHI_CONT] + _wrap_pi(_phi_raw(mode, y) - tr[T_PHI_RAW]))


@_jit
def _close_period(tr, tp, mode, y, periods, counters):
    npd = int(counters[C_NPERIOD])
    if npd >= periods.shape[0]:
        counters[C_STATUS] = STATUS_PERIOD_BUFFER
        return
    period = tp - tr[T_T0]
    phi_now = tr[T_PHI_CONT] + _wrap_pi(_phi_raw(mode, y) - tr[T_PHI_RAW])
    rec = periods[npd]
    rec[PR_TEND] = tp
    rec[PR_T] = period
    rec[PR_TAU_REL] = tr[T_STICK] / period
    rec[PR_CONTACT] = tr[T_CONTACT] / period
    rec[PR_NCROSS] = tr[T_NCROSS]
    rec[PR_NSEP] = tr[T_NSEP]
    rec[PR_NSTICK] = tr[T_NSTICK]
    rec[PR_NSLIP] = tr[T_NSLIP]
    rec[PR_RMEAN] = (y[5] - tr[T_Q5]) / period
    rec[PR_RMIN] = tr[T_RMIN]
    rec[PR_RMAX] = tr[T_RMAX]
    rec[PR_DPHI] = (phi_now - tr[T_PHI0]) / period
    rec[PR_VREL] = ((y[6] - tr[T_Q6]) / tr[T_CONTACT]) if tr[T_CONTACT] > 0 else 0.0
    counters[C_NPERIOD] = npd + 1


@_jit
def _extremum(mode, ta, tb, ya, yb, t_old, h, y_old, F, p, tr, ytmp, sections, counters):
    """
    Track min/max of R over [ta, tb]; record each interior extremum.

    The maxima of R form a Poincaré section that also catches steady orbits whose relative
    angle ψ does not advance (phase-locked forward whirl with intermittent contact).
    """
    _tracker_radius(tr, _radius(mode, yb))
    dra = _dradius(mode, ya)
    drb = _dradius(mode, yb)
    if not ((dra > 0.0 and drb < 0.0) or (dra < 0.0 and drb > 0.0)):
        return
    s = 1.0 if dra > 0.0 else -1.0
    if mode == MODE_FREE:
        tm = _bracket_root(ROOT_EXTREMUM, 0, mode, ta, tb, s * dra, s * drb, s, 0.0, t_old,
                           h, y_old, F, p, tr, ytmp, ytmp)
    else:
        tm = _component_root(1, ta, tb, s * dra, s * drb, s, t_old, h, y_old, F)
    _dense_eval(tm, t_old, h, y_old, F, ytmp)
    r = _radius(mode, ytmp)
    _tracker_radius(tr, r)
    k = int(counters[C_NSECTION])
    if k < sections.shape[0]:
        phi_c = tr[T_PHI_CONT] + _wrap_pi(_phi_raw(mode, ytmp) - tr[T_PHI_RAW])
        rec = sections[k]
        rec[SE_T] = tm
        rec[SE_R] = r
        rec[SE_PSI] = ytmp[4] - phi_c
        if mode == MODE_FREE:
            rec[SE_DPHI] = (ytmp[0] * ytmp[3] - ytmp[1] * ytmp[2]) / (r * r)
        elif mode == MODE_STICK:
            rec[SE_DPHI] = -ytmp[Y_OMEGA] * p[P_RD] / r
        else:
            rec[SE_DPHI] = ytmp[3]
        rec[SE_MODE] = mode
        rec[SE_Q5] = ytmp[5] + tr[T_Q5OFF]
        rec[SE_Q6] = ytmp[6] + tr[T_Q6OFF]
        rec[SE_PHI] = phi_c
        rec[SE_KIND] = 1.0 if dra > 0.0 else -1.0
        counters[C_NSECTION] = k + 1


@_jit_inline
def _plain_interval(mode, ta, tb, ya, yb, tr):
    """
    Account for [ta, tb] if it holds no extremum of R and no period end; return whether.

    Exactly what :func:`_process_interval` does for such an interval, without its
    searches and without the dense output: the radius range, the time in the mode and the
    continued φ.  Most steps are such intervals; the rest are left untouched for
    :func:`_process_interval`.
    """
    dra = _dradius(mode, ya)
    drb = _dradius(mode, yb)
    if (dra > 0.0 and drb < 0.0) or (dra < 0.0 and drb > 0.0):
        return False
    phi = _phi_raw(mode, yb)
    dphi = _wrap_pi(phi - tr[T_PHI_RAW])
    if abs(yb[4] - (tr[T_PHI_CONT] + dphi) - tr[T_PSI_REF]) >= TWO_PI:
        return False
    _tracker_radius(tr, _radius(mode, yb))
    _tracker_time(tr, mode, tb - ta)
    tr[T_PHI_CONT] = tr[T_PHI_CONT] + dphi
    tr[T_PHI_RAW] = phi
    return True


@_jit
def _process_interval(mode, ta, tb, ya, yb, t_old, h, y_old, F, p, tr, ytmp, ytmp2, periods,
                      sections, counters):
    """
    Account for [ta, tb] of the current step: time in mode, R extrema, period ends.

    ``ya``/``yb`` are the states at ta/tb; the dense output (t_old, h, y_old, F) is only
    read when the interval holds an extremum of R or a relative-angle period boundary.
    """
    t_lo = ta
    for i in range(NY):
        ytmp2[i] = ya[i]
    while True:
        dpsi_b = _psi_at(tr, mode, yb) - tr[T_PSI_REF]
        if abs(dpsi_b) < TWO_PI:
            _extremum(mode, t_lo, tb, ytmp2, yb, t_old, h, y_old, F, p, tr, ytmp, sections,
                      counters)
            _tracker_time(tr, mode, tb - t_lo)
            break
        sign = 1.0 if dpsi_b > 0 else -1.0
        target = tr[T_PSI_REF] + sign * TWO_PI
        tp = _bracket_root(ROOT_PERIOD, 0, mode, t_lo, tb,
                           -sign * (_psi_at(tr, mode, ytmp2) - target),
                           -sign * (dpsi_b - target + tr[T_PSI_REF]), sign, target, t_old, h,
                           y_old, F, p, tr, ytmp, ytmp)
        _dense_eval(tp, t_old, h, y_old, F, ytmp)
        if mode == MODE_STICK:
            ytmp[3] = -ytmp[Y_OMEGA] * p[P_RD] / ytmp[0]
        _extremum(mode, t_lo, tp, ytmp2, ytmp, t_old, h, y_old, F, p, tr, ytmp2, sections,
                  counters)
        _tracker_time(tr, mode, tp - t_lo)
        _close_period(tr, tp, mode, ytmp, periods, counters)
        if counters[C_STATUS] != STATUS_OK:
            return
        # The new period starts at tp; ψ_ref moves by exactly 2π so nothing drifts.
        tr[T_PHI_CONT] = tr[T_PHI_CONT] + _wrap_pi(_phi_raw(mode, ytmp) - tr[T_PHI_RAW])
        tr[T_PHI_RAW] = _phi_raw(mode, ytmp)
        _tracker_start(tr, tp, mode, ytmp)
        tr[T_PSI_REF] = target
        for i in range(NY):
            ytmp2[i] = ytmp[i]
        t_lo = tp
    tr[T_PHI_CONT] = tr[T_PHI_CONT] + _wrap_pi(_phi_raw(mode, yb) - tr[T_PHI_RAW])
    tr[T_PHI_RAW] = _phi_raw(mode, yb)


@_jit
def _record_event(events, counters, t, kind, mode_after, y_cart_x, y_cart_y, max_events):
    k = int(counters[C_NEVENT])
    if k >= max_events:
        counters[C_STATUS] = STATUS_EVENT_BUDGET
        return False
    events[k, 0] = t
    events[k, 1] = kind
    events[k, 2] = mode_after
    events[k, 3] = y_cart_x
    events[k, 4] = y_cart_y
    counters[C_NEVENT] = k + 1
    return True


@_jit
def _transition(mode, idx, y, p, ynew):
    """
    Apply the switching rule for event ``idx`` of ``mode`` at state ``y``.

    Writes the state in the new mode's coordinates to ``ynew`` and returns
    (new mode, event kind or -1).
    """
    r0 = p[P_R0]
    om_rd = y[Y_OMEGA] * p[P_RD]
    for i in range(NY):
        ynew[i] = y[i]
    if mode == MODE_FREE:
        # Contact: R reaches R0.  Polar coordinates, R set exactly to R0.
        polar_of(y, ynew)
        ynew[0] = r0 * (1.0 + R_INSET)
        m = mode_for_contact_state(ynew, p)
        if m == MODE_STICK:
            ynew[3] = -om_rd / ynew[0]
        return m, EV_CONTACT
    if idx == 0:
        # Separation: back to Cartesian on the circle R = R0.
        yp = ynew
        yp[0] = r0 * (1.0 - R_INSET)
        if mode == MODE_STICK:
            yp[3] = -om_rd / yp[0]
        tmp0, tmp1, tmp2, tmp3 = yp[0], yp[1], yp[2], yp[3]
        c, s = math.cos(tmp2), math.sin(tmp2)
        ynew[0] = tmp0 * c
        ynew[1] = tmp0 * s
        ynew[2] = tmp1 * c - tmp0 * tmp3 * s
        ynew[3] = tmp1 * s + tmp0 * tmp3 * c
        return MODE_FREE, EV_SEPARATION
    if mode == MODE_STICK:
        if idx == 1:
            return MODE_SLIP_POS, EV_SLIP  # L_F1 H reached 0: leaves into S1
        return MODE_SLIP_NEG, EV_SLIP      # L_F2 H reached 0: leaves into S2
    # A slip mode reached Σ: project onto H = 0 and apply the Filippov rule.
    ynew[3] = -om_rd / y[0]
    m, ev = decide_on_sigma(ynew, p, mode)
    return m, ev


@_jit
def run(mode, y, t, t_end, t_sample0, dt_sample, n_samples, p, rtol, atol, h_abs, max_step,
        max_events, samples, events, periods, sections, tr, counters, work):
    """
    Integrate from (t, y, mode) to t_end.

    Parameters
    ----------
    mode : int
        Mode at ``t``.
    y : float64[NY]
        State at ``t`` in the mode's coordinates; updated in place to the state at t_end.
    t, t_end : float
        Start and end time.
    t_sample0, dt_sample, n_samples : float, float, int
        Samples are written at t_sample0 + k dt_sample, k = 0 .. n_samples − 1, into
        ``samples`` (n_samples × NS).
    p : float64[NP]
        Parameters.
    rtol, atol, h_abs, max_step : float
        Tolerances, initial step and maximum step.
    max_events : int
        Event budget of this call (size of ``events``).
    samples, events, periods, sections, tr, counters, work : arrays
        Outputs (samples, events, period and extremum records, counters), the persistent
        tracker state and scratch ``work`` of shape (40, NY).

    Returns
    -------
    int
        The mode at the end; counters hold status, step counts and the next step size.

    """
    K = work[0:N_STAGES_EXT]
    F = work[N_STAGES_EXT:N_STAGES_EXT + N_DENSE]
    base = N_STAGES_EXT + N_DENSE
    f = work[base]
    y_new = work[base + 1]
    f_new = work[base + 2]
    ytmp = work[base + 3]
    ytmp2 = work[base + 4]
    g_old = work[base + 5]
    g_new = work[base + 6]
    gtmp = work[base + 7]
    ystop = work[base + 8]
    gd_old = work[base + 9]
    gd_new = work[base + 10]

    counters[C_STATUS] = STATUS_OK
    k_sample = 0
    # A sample exactly at the start time is the current state.
    while k_sample < n_samples and t_sample0 + k_sample * dt_sample <= t:
        _write_sample(mode, t, y, p, samples[k_sample])
        k_sample += 1
    if tr[T_HAS_REF] == 0.0:
        tr[T_PHI_RAW] = _phi_raw(mode, y)
        tr[T_PHI_CONT] = tr[T_PHI_RAW]
        _tracker_start(tr, t, mode, y)

    rhs(mode, y, p, f)
    counters[C_NFEV] += 1
    seg_start = t
    zeno = 0
    carried = False  # whether g_old, gd_old hold the values at y (from the last step)
    err_prev = 1.0   # error estimate of the last accepted step (PI control)
    while t < t_end:
        # Keep angles and quadratures bounded for precision: θ and φ enter only through
        # sin/cos, the quadratures only through differences (the tracker shifts alike).
        if abs(y[4]) > 1e3:
            carried = False  # the event values of the shifted state are recomputed
            shift = TWO_PI * math.floor(y[4] / TWO_PI)
            y[4] -= shift
            tr[T_PSI_REF] -= shift
        if mode != MODE_FREE and abs(y[2]) > 1e3:
            carried = False
            y[2] -= TWO_PI * math.floor(y[2] / TWO_PI)
        if abs(y[5]) > 1e6:
            tr[T_Q5] -= y[5]
            tr[T_Q5OFF] += y[5]
            y[5] = 0.0
        if abs(y[6]) > 1e6:
            tr[T_Q6] -= y[6]
            tr[T_Q6OFF] += y[6]
            y[6] = 0.0
        ne = n_events(mode)
        if not carried:
            event_values_rates(mode, y, f, p, g_old, gd_old)
        h_abs = min(h_abs, max_step)
        # min_step (10 ulp of t) is at most MIN_STEP_BOUND |t| + 1e-300; nextafter, a libm
        # call, is made only for a step that small (almost never).
        min_step_hi = MIN_STEP_BOUND * abs(t) + 1e-300
        min_step = 0.0
        if h_abs < min_step_hi:
            min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step_hi and min_step == 0.0:
                min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
            if h_abs < min_step:
                counters[C_STATUS] = STATUS_STEP_TOO_SMALL
                counters[C_T] = t
                counters[C_MODE] = mode
                return mode
            h = h_abs
            t_new = t + h
            if t_new > t_end:
                t_new = t_end
            h = t_new - t
            h_abs = abs(h)
            _rk_step(mode, y, f, h, p, K, ytmp, y_new, f_new)
            counters[C_NFEV] += N_STAGES
            err = _error_norm(mode, K, h, y, y_new, rtol, atol)
            if err < 1.0:
                # PI step control (Gustafsson; Hairer's Lund stabilisation): the error
                # estimate of DOP853 passes through zero where the solution's high
                # derivatives change sign, and the plain controller then grows the step
                # up to 10x into a rejection (a quarter of all steps here).
                e = max(err, ERR_FLOOR)
                factor = min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * e ** PI_EXPONENT
                                             * err_prev ** PI_MEMORY))
                if rejected:
                    factor = min(1.0, factor)
                err_prev = e
                h_next = h_abs * factor
                accepted = True
            else:
                h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                rejected = True
                counters[C_NREJ] += 1
        counters[C_NSTEP] += 1
        if mode == MODE_STICK:
            y_new[3] = -y_new[Y_OMEGA] * p[P_RD] / y_new[0]
        if not (math.isfinite(y_new[0]) and math.isfinite(y_new[1])
                and abs(y_new[0]) < 1e9 and abs(y_new[1]) < 1e9):
            counters[C_STATUS] = STATUS_DIVERGED
            counters[C_T] = t
            counters[C_MODE] = mode
            return mode
        event_values_rates(mode, y_new, f_new, p, g_new, gd_new)
        # Every step end must agree with the mode; the earliest violated event cuts it.
        first = -1
        t_ev = t_new
        dense_ready = False
        for i in range(ne):
            # An event function within G_FLOOR of zero at the step start sits on its surface
            # (just switched there): its sign near the start is round-off, so it is only
            # trusted where it is clearly positive.
            on_surface = g_old[i] <= G_FLOOR
            if g_new[i] <= 0.0:
                if not dense_ready:
                    _dense_prepare(mode, t, y, h, y_new, f_new, p, K, ytmp, F)
                    counters[C_NDENSE_EVENT] += 1
                    counters[C_NFEV] += N_STAGES_EXT - N_STAGES - 1
                    dense_ready = True
                if not on_surface:
                    tr_i = _find_root(i, mode, t, t_new, g_old[i], g_new[i], t, h, y, F, p,
                                      ytmp, gtmp)
                else:
                    # Started on the surface, ends on its wrong side.  If the orbit went
                    # into the mode's region and came back within the step, locate the
                    # return; otherwise the start was a switching the previous decision
                    # missed: switch at the start.
                    tr_i = t
                    for frac in SCAN:
                        ta = t + frac * h
                        ga = _g_at(i, mode, ta, t, h, y, F, p, ytmp, gtmp)
                        if ga > G_FLOOR:
                            tr_i = _find_root(i, mode, ta, t_new, ga, g_new[i], t, h, y, F,
                                              p, ytmp, gtmp)
                            break
                    if tr_i == t:
                        counters[C_NRECOVER] += 1
                if first < 0 or tr_i < t_ev:
                    t_ev = tr_i
                    first = i
        # A surface touched and left within the step (both ends on the right side): the
        # cubic Hermite of g from its values and rates at the ends flags a dip, which the
        # dense output then confirms and locates.
        for i in range(ne):
            if g_new[i] <= 0.0 or g_old[i] <= G_FLOOR:
                continue
            # Probe the dense output where the cubic dips, and wherever g turns round
            # inside the step (falling at the start, rising at the end): the cubic's error
            # can hide a shallow excursion across the surface.
            turns = gd_old[i] < 0.0 < gd_new[i]
            g_lo = min(g_old[i], g_new[i])
            dip = HERMITE_DIP * (max(-gd_old[i], 0.0) + max(gd_new[i], 0.0)) * h
            if not turns and g_lo - dip > HERMITE_MARGIN * g_lo:
                continue  # the cubic cannot dip to half its end values (see HERMITE_DIP)
            gmin, smin = _hermite_min(g_old[i], g_new[i], gd_old[i] * h, gd_new[i] * h)
            if gmin > 0.5 * g_lo and not turns:
                continue
            if not dense_ready:
                _dense_prepare(mode, t, y, h, y_new, f_new, p, K, ytmp, F)
                counters[C_NDENSE_PROBE] += 1
                counters[C_NFEV] += N_STAGES_EXT - N_STAGES - 1
                dense_ready = True
            tm = t + smin * h
            gm = _g_at(i, mode, tm, t, h, y, F, p, ytmp, gtmp)
            for frac in PROBE:
                tf = t + frac * h
                gf = _g_at(i, mode, tf, t, h, y, F, p, ytmp, gtmp)
                if gf < gm:
                    tm, gm = tf, gf
            if gm <= 0.0:
                tr_i = _find_root(i, mode, t, tm, g_old[i], gm, t, h, y, F, p, ytmp, gtmp)
                counters[C_NGRAZE] += 1
                if first < 0 or tr_i < t_ev:
                    t_ev = tr_i
                    first = i
        # State at the end of the accepted part of the step.
        if first < 0:
            t_stop = t_new
            for i in range(NY):
                ystop[i] = y_new[i]
        else:
            t_stop = t_ev
            if t_ev == t:
                for i in range(NY):
                    ystop[i] = y[i]
            else:
                _dense_eval(t_ev, t, h, y, F, ystop)
                if mode == MODE_STICK:
                    ystop[3] = -ystop[Y_OMEGA] * p[P_RD] / ystop[0]
        # Most steps hold no extremum of R and no period end: their bookkeeping needs
        # neither the dense output nor the root finders (see _plain_interval).
        done = t_stop <= t or (
            not dense_ready and _plain_interval(mode, t, t_stop, y, ystop, tr))
        if not dense_ready and (
                (k_sample < n_samples and t_sample0 + k_sample * dt_sample <= t_stop)
                or not done):
            _dense_prepare(mode, t, y, h, y_new, f_new, p, K, ytmp, F)
            counters[C_NDENSE_RECORD] += 1
            counters[C_NFEV] += N_STAGES_EXT - N_STAGES - 1
            dense_ready = True
        while k_sample < n_samples:
            ts = t_sample0 + k_sample * dt_sample
            if ts > t_stop:
                break
            if ts == t_stop:
                _write_sample(mode, ts, ystop, p, samples[k_sample])
            else:
                _dense_eval(ts, t, h, y, F, ytmp2)
                if mode == MODE_STICK:
                    ytmp2[3] = -ytmp2[Y_OMEGA] * p[P_RD] / ytmp2[0]
                _write_sample(mode, ts, ytmp2, p, samples[k_sample])
            k_sample += 1
        if not done:
            _process_interval(mode, t, t_stop, y, ystop, t, h, y, F, p, tr, ytmp, ytmp2,
                              periods, sections, counters)
            if counters[C_STATUS] != STATUS_OK:
                counters[C_T] = t
                counters[C_MODE] = mode
                return mode
        if first < 0:
            for i in range(NY):
                y[i] = y_new[i]
                f[i] = f_new[i]
            # The next step starts at y_new: its event values and rates are these.
            for i in range(ne):
                g_old[i] = g_new[i]
                gd_old[i] = gd_new[i]
            carried = True
            t = t_new
            h_abs = h_next
            continue
        carried = False
        # An event: switch at t_ev and restart the segment from the new mode's state.
        new_mode, kind = _transition(mode, first, ystop, p, y)
        if t_ev - seg_start <= 1e-12 * max(1.0, abs(t_ev)):
            zeno += 1
            if zeno > 16:
                counters[C_STATUS] = STATUS_ZENO
                counters[C_T] = t_ev
                counters[C_MODE] = mode
                return mode
        else:
            zeno = 0
        if kind >= 0:
            if new_mode == MODE_FREE:
                ex, ey = y[0], y[1]
            else:
                ex, ey = y[0] * math.cos(y[2]), y[0] * math.sin(y[2])
            if not _record_event(events, counters, t_ev, kind, new_mode, ex, ey,
                                 max_events):
                counters[C_T] = t_ev
                counters[C_MODE] = new_mode
                return new_mode
            if kind == EV_CROSSING:
                tr[T_NCROSS] += 1.0
            elif kind == EV_SEPARATION:
                tr[T_NSEP] += 1.0
            elif kind == EV_STICK:
                tr[T_NSTICK] += 1.0
            elif kind == EV_SLIP:
                tr[T_NSLIP] += 1.0
        mode = new_mode
        t = t_ev
        seg_start = t
        rhs(mode, y, p, f)
        counters[C_NFEV] += 1
        h_abs = max(min(h_next, h_abs), 1e-6)
        if zeno > 0:
            # A switch at the start of a segment: resolve what follows with finer steps.
            h_abs = max(h_abs * 0.1 ** zeno, 1e-9)
    counters[C_H] = h_abs
    counters[C_T] = t
    counters[C_MODE] = mode
    counters[C_NSAMPLE] = k_sample
    counters[C_ZENO] = zeno
    return mode
