"""The convergence tests' shortcuts before the last chunk change no result of classify."""

import pytest

from rotor_monitor.core import convergence
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.steady import classify

BASE = RotorParams(beta=0.04, zeta=0.05, gamma=0.05, r0=1.05, rd=21.0)
SURROGATE = {'tol': 1e-5, 'stat_min_time': 500.0, 'max_time': 4000.0}

# (machine, Ω, μ, classify settings): stick–slip, pure rolling and forward rub from the
# relative-period test, forward rub from the stationary test, intermittent rub from the
# section test, and a run that never converges (its last chunk explains the misses).
CASES = [
    (BASE, 0.4, 0.2, SURROGATE), (BASE, 0.4, 0.45, SURROGATE), (BASE, 0.4, 0.1658, SURROGATE),
    (BASE, 1.3, 0.12541879205732515, SURROGATE), (BASE, 1.3, 0.05354752994947216, {}),
    (BASE.replace(beta=0.1, zeta=0.03, rd=10.0), 0.7, 0.1275975417691038, SURROGATE),
]


@pytest.mark.parametrize('machine, omega, mu, settings', CASES)
def test_classify_is_the_same_without_the_shortcuts(machine, omega, mu, settings,
                                                    monkeypatch):
    p = machine.replace(omega=omega, mu=mu)
    fast = classify(p, **settings).as_dict()
    monkeypatch.setattr(convergence, '_section_may_pass', lambda *a: True)
    monkeypatch.setattr(convergence, '_period_may_pass', lambda *a: True)
    slow = classify(p, **settings).as_dict()
    assert repr(fast) == repr(slow)   # bit for bit, reason text included
