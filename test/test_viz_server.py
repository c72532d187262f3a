# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Mode 'serve' listens on loopback unless asked (issue 17), checked at the process level.

A child process logs in mode 'serve' like the detector does; the listening TCP sockets of
its whole process tree (the rerun server is a child of it) are read from /proc and must
all be on loopback by default, and on the wildcard address with ``bind='0.0.0.0'``.
ROS-free, so that it runs with rerun-sdk 0.23.1 and 0.46 alike (scripts/test).
"""

import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time
from typing import Dict, List, Set, Tuple

import pytest

pytest.importorskip('rerun')

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not os.path.isdir('/proc/net'), reason='needs Linux /proc')]

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import math, sys, numpy as np
from rotor_monitor.viz import RerunLogger, WindowView
kw = dict(web_port=int(sys.argv[1]), grpc_port=int(sys.argv[2]))
if sys.argv[3]:
    kw['bind'] = sys.argv[3]
lg = RerunLogger('serve', clearance_m=0.21e-3, view_rate_hz=0.0, **kw)
t = 1.7e9 + np.arange(2048) / 1e4
lg.log_block(t, 1e-4 * np.sin(250 * t), 1e-4 * np.cos(250 * t))
f = np.linspace(-500, 500, 101)
lg.log_window(WindowView(stamp=float(t[-1]), orbit_x=np.zeros(8), orbit_y=np.zeros(8),
                         freqs_hz=f, amp_m=np.abs(np.sinc(f / 50)) * 1e-4))
lg.flush_columns()
print('ready', lg.url, flush=True)
sys.stdin.readline()
lg.close()
print('closed', flush=True)
"""


def free_port() -> int:
    """Return a TCP port that is free on every interface now."""
    with socket.socket() as sock:
        sock.bind(('', 0))
        return sock.getsockname()[1]


def process_tree(root: int) -> Set[int]:
    """Return the pid ``root`` and all its descendants (from /proc/<pid>/stat)."""
    parent: Dict[int, int] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                stat = Path(f'/proc/{entry}/stat').read_text()
            except OSError:
                continue
            parent[int(entry)] = int(stat.rsplit(')', 1)[1].split()[1])
    tree, grew = {root}, True
    while grew:
        grew = False
        for pid, ppid in parent.items():
            if ppid in tree and pid not in tree:
                tree.add(pid)
                grew = True
    return tree


def _decode(hex_addr: str, v6: bool) -> str:
    addr, port = hex_addr.split(':')
    raw = bytes.fromhex(addr)
    if v6:
        words = b''.join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
        return f'[{socket.inet_ntop(socket.AF_INET6, words)}]:{int(port, 16)}'
    return f'{socket.inet_ntop(socket.AF_INET, raw[::-1])}:{int(port, 16)}'


def listening(pids: Set[int]) -> List[Tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state owned by one of ``pids``."""
    inodes: Set[str] = set()
    for pid in pids:
        try:
            for fd in os.listdir(f'/proc/{pid}/fd'):
                try:
                    link = os.readlink(f'/proc/{pid}/fd/{fd}')
                except OSError:
                    continue
                if link.startswith('socket:['):
                    inodes.add(link[8:-1])
        except OSError:
            continue
    out = []
    for table, v6 in (('/proc/net/tcp', False), ('/proc/net/tcp6', True)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if cols[3] == '0A' and cols[9] in inodes:  # 0A: LISTEN
                text = _decode(cols[1], v6)
                host, port = text.rsplit(':', 1)
                out.append((host.strip('[]'), int(port)))
    return out


def is_loopback(host: str) -> bool:
    """127.0.0.0/8 or ::1 (or an IPv4-mapped loopback)."""
    return host.startswith('127.') or host == '::1' or host.startswith('::ffff:127.')


def run_serving(bind: str) -> Tuple[subprocess.Popen, int, int, List[Tuple[str, int]]]:
    """Start the child, wait until it served, return it with its listening sockets."""
    web, grpc = free_port(), free_port()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO),
                                                       os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.Popen([sys.executable, '-c', CHILD, str(web), str(grpc), bind],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    line = proc.stdout.readline()
    if not line.startswith('ready'):
        proc.kill()
        _, err = proc.communicate(timeout=30)
        pytest.fail(f'the serving process did not start: {line!r} {err[-2000:]}')
    return proc, web, grpc, listening(process_tree(proc.pid))


def stop(proc: subprocess.Popen) -> None:
    """Let the child close its logger; kill its process group if it hangs."""
    try:
        proc.stdin.write('\n')
        proc.stdin.flush()
        proc.wait(timeout=30)
    except (subprocess.TimeoutExpired, BrokenPipeError):
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def test_serve_listens_on_loopback_only_by_default() -> None:
    """Default: the web viewer and gRPC ports are up, and nothing listens beyond loopback."""
    proc, web, grpc, socks = run_serving('')
    try:
        ports = {p for _, p in socks}
        assert {web, grpc} <= ports, f'expected both ports listening, got {socks}'
        exposed = [(h, p) for h, p in socks if not is_loopback(h)]
        assert not exposed, f'listening beyond loopback: {exposed}'
        # The web viewer answers on loopback (what a browser on this machine opens).
        with socket.create_connection(('127.0.0.1', web), timeout=10) as sock:
            sock.sendall(b'GET / HTTP/1.0\r\nHost: localhost\r\n\r\n')
            assert sock.recv(64).startswith(b'HTTP/1.')
        # From another address of this machine, if it has one, the ports are closed.
        try:
            other = socket.gethostbyname(socket.gethostname())
        except OSError:
            other = '127.0.0.1'
        if not other.startswith('127.'):
            with socket.socket() as sock:
                sock.settimeout(2.0)
                assert sock.connect_ex((other, web)) != 0
    finally:
        stop(proc)
    assert proc.returncode == 0, proc.stderr.read()[-2000:]
    assert 'closed' in proc.stdout.read()


def test_serve_binds_the_requested_address_with_a_warning() -> None:
    """bind='0.0.0.0' listens on the wildcard address, and the start says so (stderr)."""
    proc, web, grpc, socks = run_serving('0.0.0.0')
    try:
        wildcard = {p for h, p in socks if h in ('0.0.0.0', '::')}
        assert {web, grpc} <= wildcard, f'expected both ports on 0.0.0.0, got {socks}'
    finally:
        stop(proc)
    err = proc.stderr.read()
    assert 'no access control' in err and 'rerun_bind is 0.0.0.0' in err


def test_server_dies_with_a_killed_logger() -> None:
    """A logger killed outright (SIGKILL) leaves no server holding the ports and the data."""
    proc, web, grpc, socks = run_serving('')
    tree = process_tree(proc.pid) - {proc.pid}
    assert tree, 'the server should be a child process'
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(Path(f'/proc/{p}').exists() for p in tree):
        time.sleep(0.1)
    alive = [p for p in tree if Path(f'/proc/{p}').exists()
             and Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()[0] != 'Z']
    for p in alive:  # never leave one behind, even when failing
        os.kill(p, signal.SIGKILL)
    assert not alive, f'server processes left running: {alive}'
