"""
Start and stop the rotor_monitor nodes as OS processes, the way ``ros2 run`` does.

Shared by ``scripts/demo`` (:mod:`rotor_monitor.demo`), the process-level tests and
``benchmarks/soak.py``. Only :class:`DiagnosticsListener` touches ROS, and it imports
rclpy lazily, so the rest works in a ROS-free interpreter.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Dict, List, Optional, Sequence

PACKAGE = 'rotor_monitor'
#: DDS domain of the demo unless the environment names one (the tests reserve theirs, see
#: test/support/domains.py).
DEMO_DOMAIN_ID = 42
#: Variables naming the demo's domain, first one set wins (then :data:`DEMO_DOMAIN_ID`).
DOMAIN_ID_VARIABLES = ('ROS_DOMAIN_ID', 'ROTOR_MONITOR_DEMO_DOMAIN_ID')
#: Largest ROS_DOMAIN_ID (ROS 2's documented range is 0 to 232).
MAX_DOMAIN_ID = 232


def domain_id(text: str) -> int:
    """
    Parse a ROS_DOMAIN_ID.

    Raises
    ------
    ValueError
        If ``text`` is not an integer in 0 to :data:`MAX_DOMAIN_ID`.

    """
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f'must be an integer in 0 to {MAX_DOMAIN_ID}, got {text!r}') from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise ValueError(f'must be an integer in 0 to {MAX_DOMAIN_ID}, got {value}')
    return value


def demo_domain_id(env: Optional[Dict[str, str]] = None) -> int:
    """
    Return the demo's domain: the first of :data:`DOMAIN_ID_VARIABLES` set, else 42.

    An exported ``ROS_DOMAIN_ID`` is honoured as by any ROS tool.

    Parameters
    ----------
    env : dict, optional
        Environment to read (default ``os.environ``); an empty value counts as unset.

    Returns
    -------
    int
        The domain id.

    Raises
    ------
    ValueError
        ``'<VARIABLE>=<value>: <reason>'`` if the value is not a domain id.

    """
    env = os.environ if env is None else env
    for name in DOMAIN_ID_VARIABLES:
        text = env.get(name, '').strip()
        if text:
            try:
                return domain_id(text)
            except ValueError as exc:
                raise ValueError(f'{name}={text}: {exc}') from None
    return DEMO_DOMAIN_ID


_LOG_ROOT = Path(os.environ.get('TMPDIR', '/tmp'))


def resolve_executable(executable: str, package: str = PACKAGE) -> Path:
    """
    Find an executable of a package exactly as ``ros2 run`` does.

    ``ros2run`` takes the package prefix from the ament index (``AMENT_PREFIX_PATH``),
    then looks for an executable file of that name in ``<prefix>/lib/<package>``.

    Parameters
    ----------
    executable : str
        Name of the executable, e.g. ``'sim'``.
    package : str
        ROS package name.

    Returns
    -------
    pathlib.Path
        Absolute path of the executable.

    Raises
    ------
    LookupError
        If the package is not in the ament index or has no such executable.

    """
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError

    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, OSError) as exc:  # OSError: AMENT_PREFIX_PATH unset
        raise LookupError(
            f'package {package!r} is not in the ament index (AMENT_PREFIX_PATH='
            f"{os.environ.get('AMENT_PREFIX_PATH', '')!r})") from exc
    path = Path(prefix) / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise LookupError(f'no executable {executable!r} in {path.parent}')
    return path


def child_env(domain_id: int, prefix: Optional[str] = None,
              base: Optional[Dict[str, str]] = None) -> Dict[str, str]:
    """
    Build the environment for a node process: loopback-only DDS in its own domain.

    The whole parent environment is passed through: the ROS wheels' start-up hook has
    already set ``LD_LIBRARY_PATH`` and its guard variable, and a child that got the
    guard without the library path could not load the ROS libraries.

    Parameters
    ----------
    domain_id : int
        ``ROS_DOMAIN_ID`` for the child.
    prefix : str, optional
        Install prefix holding ``lib/rotor_monitor`` (default: this interpreter's
        ``sys.prefix``, i.e. the venv). It goes first on ``AMENT_PREFIX_PATH``, and its
        ``bin`` first on ``PATH`` so that the wrappers' ``#!/usr/bin/env python3`` finds
        the interpreter the package is installed in, as in an activated venv (without it
        they re-execute themselves with ``<prefix>/bin/python3``: one exec more).
    base : dict, optional
        Environment to start from (default ``os.environ``).

    Returns
    -------
    dict
        The environment.

    """
    env = dict(os.environ if base is None else base)
    prefix = sys.prefix if prefix is None else prefix
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('ROS_LOCALHOST_ONLY', None)
    ament = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p and p != prefix]
    env['AMENT_PREFIX_PATH'] = os.pathsep.join([prefix] + ament)
    path = [p for p in env.get('PATH', '').split(os.pathsep) if p]
    env['PATH'] = os.pathsep.join([os.path.join(prefix, 'bin')] + path)
    env['PYTHONUNBUFFERED'] = '1'
    # Node logs go to the process's stderr, not to ~/.ros/log.
    env.setdefault('ROS_LOG_DIR', os.path.join(_LOG_ROOT, 'rotor_monitor_ros_log'))
    return env


class NodeProcess:
    """
    One node started as an OS process, with its output captured to a log file.

    Parameters
    ----------
    executable : str or pathlib.Path
        The program (normally from :func:`resolve_executable`).
    args : sequence of str
        Its arguments, e.g. ``['--ros-args', '-p', 'mu:=0.3']``.
    env : dict
        Its environment (see :func:`child_env`).
    log_path : pathlib.Path
        File that receives its stdout and stderr.

    """

    def __init__(self, executable: 'str | Path', args: Sequence[str], env: Dict[str, str],
                 log_path: Path) -> None:
        """Start the process."""
        self.argv = [str(executable), *args]
        self.log_path = Path(log_path)
        #: Set once :meth:`stop` or :meth:`kill` was called: an exit after it is no crash.
        self.stopped = False
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, 'wb')
        # A session of its own: a Ctrl-C in the terminal reaches only the orchestrator,
        # which then stops each node with its own SIGINT and checks its exit status.
        self.popen = subprocess.Popen(
            self.argv, env=env, stdin=subprocess.DEVNULL, stdout=self._log,
            stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def pid(self) -> int:
        """Process id."""
        return self.popen.pid

    def running(self) -> bool:
        """Return True while the process has not exited."""
        return self.popen.poll() is None

    def crashed(self) -> bool:
        """Return True if the process exited without being stopped."""
        return not self.stopped and self.popen.poll() is not None

    def output(self) -> str:
        """Return everything the process printed so far (it writes the file itself)."""
        return self.log_path.read_text(errors='replace')

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """
        Send a signal and wait for the exit.

        Parameters
        ----------
        sig : int
            Signal to send (SIGINT as Ctrl-C in ``ros2 run``, or SIGTERM).
        timeout : float
            Seconds to wait before the process is killed.

        Returns
        -------
        int
            The exit status; ``-9`` if it had to be killed.

        """
        self.stopped = True
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        self._log.close()
        return self.popen.returncode

    def kill(self) -> None:
        """Kill the process (and anything it started) at once."""
        self.stopped = True
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(10)
        self._log.close()


def status_values(status: Any) -> Dict[str, str]:
    """Return the key/values of a diagnostic_msgs/DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


class DiagnosticsListener:
    """
    Collect ``/diagnostics`` and the sim's ``sim/ground_truth`` in a background thread.

    Uses its own rclpy context on the given domain, so it neither needs nor disturbs a
    global ``rclpy.init()``.

    Parameters
    ----------
    domain_id : int
        DDS domain of the nodes to listen to.
    node_name : str
        Name of the listening node.
    ground_truth : bool
        Also subscribe to ``sim/ground_truth`` (one status per block).
    block_stamps : bool
        Also subscribe to ``rotor_state`` (one message per block, stamped like the block)
        and keep its stamps (:meth:`block_stamps_ns`).

    Attributes
    ----------
    records : list of dict
        One entry per received status: ``wall`` (monotonic receive time, s), ``topic``,
        ``name``, ``hardware_id``, ``level`` (int), ``message``, ``values`` (dict),
        ``stamp`` (header stamp of the array in s, or None).

    """

    def __init__(self, domain_id: int, node_name: str = 'rotor_monitor_listener',
                 ground_truth: bool = True, block_stamps: bool = False) -> None:
        """Create the node and start spinning."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from rotor_monitor.ros.background import BackgroundNode

        self.records: List[Dict[str, Any]] = []
        self._stamps_ns: List[int] = []
        self._lock = threading.Lock()
        self._bg = BackgroundNode(node_name, domain_id, period_s=0.05)
        self._node = self._bg.node
        # Best effort matches both reliable and best-effort publishers.
        qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._node.create_subscription(DiagnosticArray, '/diagnostics', self._on_array, qos)
        if ground_truth:
            self._node.create_subscription(
                DiagnosticStatus, 'sim/ground_truth', self._on_truth, qos)
        if block_stamps:
            from sensor_msgs.msg import JointState
            self._node.create_subscription(JointState, 'rotor_state', self._on_state, qos)
        self._bg.start()

    def _add(self, topic: str, status: Any, stamp: Optional[float]) -> None:
        record = {
            'wall': time.monotonic(), 'topic': topic, 'name': status.name,
            'hardware_id': status.hardware_id, 'level': int.from_bytes(status.level, 'little')
            if isinstance(status.level, bytes) else int(status.level),
            'message': status.message, 'values': status_values(status), 'stamp': stamp}
        with self._lock:
            self.records.append(record)

    def _on_array(self, msg: Any) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        for status in msg.status:
            self._add('/diagnostics', status, stamp)

    def _on_truth(self, msg: Any) -> None:
        self._add('sim/ground_truth', msg, None)

    def _on_state(self, msg: Any) -> None:
        with self._lock:
            self._stamps_ns.append(msg.header.stamp.sec * 1_000_000_000
                                   + msg.header.stamp.nanosec)

    def block_stamps_ns(self) -> List[int]:
        """Return the distinct ``rotor_state`` stamps received so far [ns], sorted."""
        with self._lock:
            return sorted(set(self._stamps_ns))

    def snapshot(self) -> List[Dict[str, Any]]:
        """Return a copy of the records received so far."""
        with self._lock:
            return list(self.records)

    def wait_for(self, predicate: Any, timeout: float, since: int = 0) -> Optional[Dict]:
        """
        Wait until a record satisfies ``predicate``.

        Parameters
        ----------
        predicate : callable
            ``predicate(record) -> bool``.
        timeout : float
            Seconds to wait at most.
        since : int
            Only records with at least this index count.

        Returns
        -------
        dict or None
            The first matching record, or None on timeout.

        """
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                for record in self.records[since:]:
                    if predicate(record):
                        return record
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.05)

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._bg.close(5)


def install_layout_problems(prefix: 'str | Path', package: str = PACKAGE,
                            executables: Sequence[str] = ('sim', 'detector')) -> List[str]:
    """
    Check that an install prefix has what ``ros2 run`` and ``ros2 launch`` look for.

    Parameters
    ----------
    prefix : str or pathlib.Path
        The install prefix (a venv after ``pip install``, or ``install/<package>`` of an
        isolated colcon build).
    package : str
        ROS package name.
    executables : sequence of str
        Executables expected in ``<prefix>/lib/<package>``.

    Returns
    -------
    list of str
        One line per problem; empty if the layout is complete.

    """
    prefix = Path(prefix)
    problems = []
    for exe in executables:
        path = prefix / 'lib' / package / exe
        if not path.is_file():
            problems.append(f'missing executable {path}')
        elif not os.access(path, os.X_OK):
            problems.append(f'{path} is not executable')
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    if not marker.is_file():
        problems.append(f'missing ament index marker {marker}')
    share = prefix / 'share' / package
    if not (share / 'package.xml').is_file():
        problems.append(f'missing {share / "package.xml"}')
    if not list((share / 'config').glob('*.yaml')):
        problems.append(f'no parameter files in {share / "config"}')
    if not list((share / 'launch').glob('*.launch.py')):
        problems.append(f'no launch files in {share / "launch"}')
    return problems
