"""
The friction estimate and the margin to dry whip as per-window trends (issue 16).

Series of :func:`friction_groups` join the trend table of
:mod:`rotor_monitor.viz.panels.trends`: μ with its interval and the typed μ in their own
tab (``/friction``), speed / Ω_c from the estimate beside the typed-μ margin
(``/margin``), and Ω_c from the estimate and the rpm left to it beside the rotor speed
(``/speed``).  Windows without an estimate log nothing (their rows are all NaN).
"""

from __future__ import annotations

from rotor_monitor.viz import style
from rotor_monitor.viz.settings import VizSettings

#: Colours of an estimate and of its interval's ends.
ESTIMATE = (148, 103, 189)
BOUND = (197, 176, 213)


def _fields(*names: str) -> tuple:
    # Sources of trends.WindowColumns: NaN without an estimate; Ω_c is inf where
    # μ ≤ μ_lim, drawn as no point.
    return tuple(('friction', n) for n in names)


def friction_groups(settings: VizSettings) -> tuple:
    """Return the friction series in the form of :func:`trends.groups`."""
    del settings  # the same series for every setting
    return (
        ('friction/mu', False, (('μ estimate', ESTIMATE), ('μ 2.5 %', BOUND),
                                ('μ 97.5 %', BOUND), ('typed μ', style.GRID)),
         _fields('mu', 'mu_lo', 'mu_hi', 'typed_mu')),
        ('margin/estimate', False, (('Ω/Ω_c (μ estimate)', ESTIMATE),
                                    ('Ω/Ω_c low', BOUND), ('Ω/Ω_c high', BOUND)),
         _fields('speed_ratio', 'speed_ratio_lo', 'speed_ratio_hi')),
        ('speed/critical_estimate', False, (('Ω_c [rpm] (μ estimate)', ESTIMATE),
                                            ('Ω_c low [rpm]', BOUND),
                                            ('Ω_c high [rpm]', BOUND),
                                            ('rpm to Ω_c (estimate)', style.ALERT)),
         _fields('omega_c_rpm', 'omega_c_lo_rpm', 'omega_c_hi_rpm', 'rpm_to_omega_c')),
    )
