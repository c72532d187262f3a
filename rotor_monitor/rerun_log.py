"""
Compatibility path: the Rerun logging moved to :mod:`rotor_monitor.viz`.

``from rotor_monitor.rerun_log import RerunLogger, WindowView, ...`` keeps working for
outside code; the package itself imports :mod:`rotor_monitor.viz`.
"""

from rotor_monitor.viz import *  # noqa: F401,F403 - the old module's public names
from rotor_monitor.viz import __all__  # noqa: F401
