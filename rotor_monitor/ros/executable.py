"""
The executables ``ros2 run`` starts (``lib/rotor_monitor/sim`` and ``.../detector``).

Each is a small script that first makes sure its interpreter can import rotor_monitor
(else it re-executes itself with ``<prefix>/bin/python3``, or says in one line that it
cannot), then calls :func:`run` with its node module. Only the standard
library is imported here: the node module takes seconds to import (numba, rclpy), and a
Ctrl-C meanwhile must end the process as quietly as one later on; and the BLAS thread
count (:data:`BLAS_THREADS`) must be in the environment before NumPy loads OpenBLAS.
"""

import importlib
import os
import signal
import sys
from typing import NoReturn

#: The signals that stop a node (as rotor_monitor.ros.runner.STOP_SIGNALS, which imports
#: rclpy).
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: OpenBLAS threads of a node process, unless ``OPENBLAS_NUM_THREADS`` is set: the nodes'
#: BLAS calls are small (a window's vectors, a few thousand values), and OpenBLAS hands
#: them to worker threads that then spin-wait for the next call on another core. In the
#: detector at real time that cost 0.04 s of CPU per 11 s of signal, a quarter to a third
#: of the detector's own work, for no speed-up (measured with the thread CPU times).
BLAS_THREADS = '1'


def run(module: str) -> NoReturn:
    """
    Run ``main()`` of a node module as this process, and exit with its status.

    OpenBLAS gets :data:`BLAS_THREADS` threads unless ``OPENBLAS_NUM_THREADS`` is set.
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
    os.environ.setdefault('OPENBLAS_NUM_THREADS', BLAS_THREADS)
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        status = 0
    else:
        status = main()
    for sig in _STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    sys.exit(status)
