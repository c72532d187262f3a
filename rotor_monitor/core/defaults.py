"""
Default tolerances and budgets of the integrator and of the steady-state criterion.

This module imports nothing, so that the command line can show them in ``--help``
without loading the compiled integrator.
"""

#: DOP853 relative and absolute tolerances.
RTOL = 1e-9
ATOL = 1e-12
#: Largest step in τ (it also bounds how long a grazing could hide inside one step).
MAX_STEP = 0.5
#: Steady-state tolerance (relative): the cycles of the converged stretch agree to this.
STEADY_TOL = 1e-7
#: Relative standard error of the mean that ends a run on irregular (chaotic or
#: quasi-periodic) but statistically steady motion.
STAT_TOL = 5e-3
#: τ budget of one classification, τ between convergence checks, τ before the first.
MAX_TIME = 20000.0
CHUNK = 50.0
MIN_TIME = 50.0
#: Irregular motion is judged statistically steady only after this τ.
STAT_MIN_TIME = 4000.0
