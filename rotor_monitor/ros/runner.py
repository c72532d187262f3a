"""The process life cycle both nodes share: arguments, rclpy start-up, spin, clean exit."""

from __future__ import annotations

import _thread
import argparse
import logging
import os
import re
import signal
import sys
import threading
import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple, Type

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from rotor_monitor.core.one_line_parser import OneLineParser
from rotor_monitor.interface.diagnostics import ERROR, WARN
from rotor_monitor.params.spec import ParamSpec
from rotor_monitor.params.tables import help_lines


def log_at(logger: Any, level: int, text: str) -> None:
    """Log a line at a diagnostics level (OK is info) with an rclpy logger."""
    if level >= ERROR:
        logger.error(text)
    elif level == WARN:
        logger.warn(text)
    else:
        logger.info(text)


class RosLogHandler(logging.Handler):
    """
    Forward the package's Python log records (``rotor_monitor.*``) to a node's rclpy logger.

    The ROS-free modules log with :mod:`logging` (e.g. the Rerun sink: a recording that
    could not reach its viewer at close); in a node their lines belong in the node's log,
    with its name and the ROS log configuration, once.

    Parameters
    ----------
    logger : rclpy logger
        ``node.get_logger()``.

    """

    def __init__(self, logger: Any) -> None:
        super().__init__(logging.INFO)
        self._ros = logger

    def emit(self, record: logging.LogRecord) -> None:
        """Log the record's message at the matching rclpy severity."""
        try:
            text = record.getMessage()
        except Exception:  # noqa: B902 - a bad format string must not stop the node
            self.handleError(record)
            return
        if record.levelno >= logging.ERROR:
            self._ros.error(text)
        elif record.levelno >= logging.WARNING:
            self._ros.warn(text)
        else:
            self._ros.info(text)

    def attach(self) -> 'RosLogHandler':
        """Start forwarding (the package logger passes INFO and above); return self."""
        root = logging.getLogger('rotor_monitor')
        root.addHandler(self)
        if root.level == logging.NOTSET or root.level > logging.INFO:
            root.setLevel(logging.INFO)
        return self

    def detach(self) -> None:
        """Stop forwarding (the node is destroyed)."""
        logging.getLogger('rotor_monitor').removeHandler(self)


#: Where in rcl's sources an error was raised (``, at /path/arguments.c:352``).
_RCL_SOURCE_LOCATION = re.compile(r',?\s*at \S+\.c:\d+')


def rcl_error_line(exc: BaseException) -> str:
    """
    Return rcl's reason for refusing the ROS arguments, as one line for the user.

    rcl's text repeats a generic prefix, names its C source lines and can span lines
    (a YAML error); the rule or file it could not parse and why stay.

    Examples
    --------
    >>> rcl_error_line(RuntimeError(
    ...     "Failed to parse ROS arguments: Couldn't parse trailing -p flag. No parameter "
    ...     'override rule found., at /project/src/rcl/arguments.c:356'))
    "Couldn't parse trailing -p flag. No parameter override rule found"

    """
    text = _RCL_SOURCE_LOCATION.sub('', str(exc))
    text = text.replace('Failed to parse ROS arguments:', '').replace(
        'Error: error not set', '')
    return ' '.join(text.split()).rstrip(' ,.')


def parse_cli(argv: Sequence[str], prog: str, description: str,
              params: Iterable[ParamSpec]) -> None:
    """
    Parse a node's non-ROS arguments: there are none but ``--help``, which lists the table.

    Parameters
    ----------
    argv : sequence of str
        The arguments after the program name, ROS arguments removed.
    prog : str
        Executable name, also the name of its parameter file in share/rotor_monitor/config.
    description : str
        What the node does, for ``--help``.
    params : iterable of ParamSpec
        The node's parameters, listed with default, unit, range and description.

    Raises
    ------
    SystemExit
        After ``--help`` (status 0) or on an unknown argument (status 2).

    """
    lines = help_lines(params)
    parser = OneLineParser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description=description,
        epilog='ROS parameters (--ros-args -p name:=value, or --params-file '
               'share/rotor_monitor/config/machine.yaml for the machine and --params-file '
               f'share/rotor_monitor/config/{prog}.yaml for the rest):\n' + '\n'.join(lines))
    parser.parse_args(list(argv))


#: The signals that stop a node (Ctrl-C, and what ``ros2 launch`` sends after a timeout).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: How long a stop signal repeated during the shutdown is ignored [s]: longer than a
#: recording takes to close, and as long as ``ros2 launch`` waits before its SIGKILL.
SHUTDOWN_GRACE_S = 10.0
#: How long the callback that runs at a stop signal may take to return [s] before it is
#: interrupted (a JIT compilation takes tens of seconds).
CALLBACK_GRACE_S = 2.0


class StopSignals:
    """
    SIGINT/SIGTERM of a node process: the first one stops it, repeats wait for a clean exit.

    A Ctrl-C in the terminal of ``ros2 launch`` reaches each node twice, from the terminal
    and again from launch; a second KeyboardInterrupt used to land in the shutdown (the
    detector's final flush of its recording) and end it with a traceback. These handlers
    are installed before ``rclpy.init``, whose own handlers shut the ROS context down
    and then call them:

    - during start-up (before the node spins) the first signal raises KeyboardInterrupt,
      so that a long start-up (JIT compilation) stops at once;
    - while the node spins it lets the callback that runs finish (the context is shut
      down, so the executor returns after it) and interrupts it only if it has not
      returned after ``callback_grace_s``;
    - any further signal, and any signal once the shutdown began, is ignored for
      ``grace_s`` seconds from the first (with a line on stderr); after that the process
      exits at once with status 1, so that a shutdown that hangs can still be ended.

    Parameters
    ----------
    name : str
        Executable name for the messages.
    grace_s : float
        How long repeated signals are ignored [s].
    callback_grace_s : float
        How long a callback may run on after the first signal [s].
    clock : callable
        Monotonic clock [s] of ``grace_s``.

    """

    def __init__(self, name: str, grace_s: float = SHUTDOWN_GRACE_S,
                 callback_grace_s: float = CALLBACK_GRACE_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Prepare the handlers (:meth:`install` installs them)."""
        self.name = name
        self.grace_s = grace_s
        self.callback_grace_s = callback_grace_s
        self._clock = clock
        self._previous: Dict[int, Any] = {}
        self._phase = 'starting'  # then 'spinning', then 'stopping'
        self._interrupt_due = False
        self._timer: Optional[threading.Timer] = None
        #: Clock reading at the first stop signal or at the start of the shutdown.
        self.stop_since: Optional[float] = None

    def install(self) -> None:
        """Install the handlers for STOP_SIGNALS (main thread only), keeping the old ones."""
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)

    def restore(self) -> None:
        """Put back the handlers that were installed before :meth:`install`."""
        self._cancel_timer()
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def spinning(self) -> None:
        """Mark the start of spinning: a first signal no longer raises at once."""
        self._phase = 'spinning'

    def stopping(self) -> None:
        """Mark the start of the shutdown: every signal from now on is a repeat."""
        self._phase = 'stopping'
        self._cancel_timer()
        if self.stop_since is None:
            self.stop_since = self._clock()

    def _cancel_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _interrupt_callback(self) -> None:
        """Interrupt the main thread if it still spins (from a timer thread)."""
        if self._phase == 'spinning' and self._previous:
            self._interrupt_due = True
            _thread.interrupt_main(signal.SIGINT)  # runs _on_signal in the main thread

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self._interrupt_due:
            self._interrupt_due = False
            if self._phase == 'spinning':
                raise KeyboardInterrupt  # the callback did not return in time
            return  # it did, just before the interrupt
        now = self._clock()
        if self.stop_since is None:
            self.stop_since = now
            if self._phase == 'starting':
                raise KeyboardInterrupt
            self._timer = threading.Timer(self.callback_grace_s, self._interrupt_callback)
            self._timer.daemon = True
            self._timer.start()
            return
        what = signal.Signals(signum).name
        waited = now - self.stop_since
        if waited < self.grace_s:
            print(f'{self.name}: {what} during the shutdown ignored (finishing it; a signal '
                  f'after {self.grace_s:g} s ends the process at once)', file=sys.stderr,
                  flush=True)
            return
        print(f'{self.name}: {what} after {waited:.0f} s of shutdown: exiting now (status 1); '
              'a recording may be incomplete', file=sys.stderr, flush=True)
        os._exit(1)


def run_node(name: str, args: Optional[Sequence[str]], parse_cli: Callable[[List[str]], None],
             make_node: Callable[[], Node],
             spin: Callable[[Node, SingleThreadedExecutor], None],
             config_errors: Tuple[Type[Exception], ...]) -> int:
    """
    Run a node process until SIGINT/SIGTERM or until ``spin`` returns.

    SIGINT and SIGTERM are handled by :class:`StopSignals` throughout. With ``args`` None
    (the process's own command line, see :mod:`rotor_monitor.ros.executable`) its
    handlers stay installed after the return, for the process's exit; otherwise (a call
    from a test) the previous handlers are put back.

    Parameters
    ----------
    name : str
        Executable name used in error messages.
    args : sequence of str, optional
        Command line (default ``sys.argv``); ROS arguments follow ``--ros-args``.
    parse_cli : callable
        Parses the non-ROS arguments (``--help`` raises SystemExit).
    make_node : callable
        Builds the node; raises one of ``config_errors`` for invalid parameters.
    spin : callable
        Spins ``(node, executor)``.
    config_errors : tuple of exception types
        The node's own invalid-parameter errors.

    Returns
    -------
    int
        0 on a normal or signalled exit, 2 for invalid parameters or arguments.

    """
    argv = list(sys.argv if args is None else args)
    signals = StopSignals(name)
    signals.install()
    try:
        return _run(name, argv, parse_cli, make_node, spin, config_errors, signals)
    except KeyboardInterrupt:  # a stop signal before the node spins
        return 0
    finally:
        if args is not None:
            signals.restore()


def _run(name: str, argv: List[str], parse_cli: Callable[[List[str]], None],
         make_node: Callable[[], Node], spin: Callable[[Node, SingleThreadedExecutor], None],
         config_errors: Tuple[Type[Exception], ...], signals: StopSignals) -> int:
    """Run the node of :func:`run_node` with the stop signals handled by ``signals``."""
    try:
        # rcl parses every ROS argument here (rules, parameter files, log levels).
        own_args = remove_ros_args(argv)[1:]
    except _rclpy.RCLError as exc:
        print(f'{name}: invalid ROS arguments: {rcl_error_line(exc)}', file=sys.stderr)
        return 2
    try:
        parse_cli(own_args)
    except SystemExit as exc:  # --help or an unknown argument
        return int(exc.code or 0)
    node: Optional[Node] = None
    status = 0
    try:
        try:
            rclpy.init(args=argv)
        except _rclpy.RCLError as exc:  # e.g. an invalid ROS_DOMAIN_ID
            print(f'{name}: cannot start ROS: {rcl_error_line(exc)}', file=sys.stderr)
            return 2
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        signals.spinning()
        spin(node, executor)
    except config_errors as exc:
        print(f'{name}: invalid parameter {exc}', file=sys.stderr)
        status = 2
    except ParameterException as exc:
        print(f'{name}: invalid parameter: {exc}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: B902 - after a signal, rcl calls fail with context errors
        if rclpy.ok():
            raise
    finally:
        signals.stopping()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
