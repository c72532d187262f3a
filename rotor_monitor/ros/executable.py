"""
The executables ``ros2 run`` starts (``lib/rotor_monitor/sim`` and ``.../detector``).

Each is a small script that first makes sure its interpreter can import rotor_monitor
(else it re-executes itself with ``<prefix>/bin/python3``, or says in one line that it
cannot), then calls :func:`run` with its node module. Only the standard
library is imported here: the node module takes seconds to import (numba, rclpy), and a
Ctrl-C meanwhile must end the process as quietly as one later on.
"""

import importlib
import signal
import sys
from typing import NoReturn

#: The signals that stop a node (as rotor_monitor.ros.runner.STOP_SIGNALS, which imports
#: rclpy).
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run(module: str) -> NoReturn:
    """
    Run ``main()`` of a node module as this process, and exit with its status.

    SIGINT or SIGTERM during the import exits with status 0; from then on the node's
    runner (:class:`rotor_monitor.ros.runner.StopSignals`) handles them. For the exit
    itself they are ignored: Python's finalisation puts back the default action of
    every handler set from Python except SIG_IGN, so a repeated Ctrl-C there would kill
    the process by its signal (exit status -2) after a clean shutdown.

    Parameters
    ----------
    module : str
        The node module, e.g. ``'rotor_monitor.sim.node'``; its ``main()`` returns the
        exit status.

    """
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        status = 0
    else:
        status = main()
    for sig in _STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    sys.exit(status)
