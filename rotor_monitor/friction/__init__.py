"""
Identification of the rub friction μ (and γ) from the detector's windows (ROS-free).

:mod:`.observations` says what one window tells about (μ, γ) (closed forms of the
paper's rolling analysis), :mod:`.surrogate` computes τ_rel(Ω, μ | γ) with the exact core
lazily and off the caller's thread, and :mod:`.estimator` keeps the posterior of μ
(settings in :mod:`.config`, results in :mod:`.estimate`) and derives Ω_c, μ_lim and the
margin to dry whip.  Method and accuracy: docs/friction.md.
"""

from rotor_monitor.friction.config import FrictionConfig
from rotor_monitor.friction.estimate import FrictionEstimate, TypedMuCheck
from rotor_monitor.friction.estimator import FrictionEstimator
from rotor_monitor.friction.observations import (CoastDownOnset, critical_mu,
                                                 rolling_bound, WindowObservation)
from rotor_monitor.friction.surrogate import (compute_column, SurrogateConfig,
                                              TauRelColumn, TauRelSurrogate)

__all__ = [
    'CoastDownOnset', 'FrictionConfig', 'FrictionEstimate', 'FrictionEstimator',
    'SurrogateConfig', 'TauRelColumn', 'TauRelSurrogate', 'TypedMuCheck', 'compute_column',
    'critical_mu', 'rolling_bound', 'WindowObservation',
]
