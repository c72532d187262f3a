# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Helpers of the node tests: spin an executor until a condition holds, run a node process.

test_sim_node and test_detector_node import them; the private rclpy context of the
in-process tests is the ``ctx`` fixture of conftest.py.
"""

import os
from pathlib import Path
import subprocess
import sys
import time

from rotor_monitor.demo.processes import child_env

REPO = Path(__file__).resolve().parents[2]


def spin_until(executor, cond, timeout=10.0):
    """Spin until cond() holds; fail on timeout."""
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, 'timed out waiting for messages'
        executor.spin_once(timeout_sec=0.01)


def start_node(exe, domain_id, *params, cwd=None):
    """Start scripts/<exe> with ``-p`` parameters as ``ros2 run`` would; output on stdout."""
    env = child_env(domain_id)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO), env.get('PYTHONPATH', '')])
    args = [sys.executable, str(REPO / 'scripts' / exe), '--ros-args']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, stdin=subprocess.DEVNULL, start_new_session=True,
                            cwd=None if cwd is None else str(cwd))


def read_until(proc, word, timeout=60.0):
    """Return the output lines of a process up to the first one with ``word``; fail if none."""
    lines = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if word in line or not line:
            break
    assert word in lines[-1], ''.join(lines)
    return lines


def kill_if_running(proc):
    """Kill a process that still runs (after a failure) and reap it."""
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)
