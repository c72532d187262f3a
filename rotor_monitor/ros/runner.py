"""The process life cycle both nodes share: arguments, rclpy start-up, spin, clean exit."""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any, Callable, Iterable, List, Optional, Sequence, Tuple, Type

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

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
    parser = argparse.ArgumentParser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description=description,
        epilog='ROS parameters (--ros-args -p name:=value, or --params-file '
               'share/rotor_monitor/config/machine.yaml for the machine and --params-file '
               f'share/rotor_monitor/config/{prog}.yaml for the rest):\n' + '\n'.join(lines))
    parser.parse_args(list(argv))


def run_node(name: str, args: Optional[Sequence[str]], parse_cli: Callable[[List[str]], None],
             make_node: Callable[[], Node],
             spin: Callable[[Node, SingleThreadedExecutor], None],
             config_errors: Tuple[Type[Exception], ...]) -> int:
    """
    Run a node process until SIGINT/SIGTERM or until ``spin`` returns.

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
    try:
        rclpy.init(args=argv)
    except _rclpy.RCLError as exc:  # e.g. an invalid ROS_DOMAIN_ID
        print(f'{name}: cannot start ROS: {rcl_error_line(exc)}', file=sys.stderr)
        return 2
    node: Optional[Node] = None
    status = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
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
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
