"""
Mode 'serve': the web viewer and gRPC server, hosted by the ``rerun`` executable.

The SDK's ``serve_grpc`` / ``serve_web_viewer`` (and 0.23's ``serve_web``) take no bind
address and listen on every interface.  The ``rerun`` executable that ships with the SDK
takes ``--bind`` (0.23.1 and 0.46 alike), so the logger starts it as a child process,
bound to ``127.0.0.1`` unless asked otherwise, and streams to it with ``connect_grpc``.
"""

from __future__ import annotations

import ctypes
import logging
import signal
import socket
import subprocess
import time
from typing import List, Optional

from rotor_monitor.viz import sdk
from rotor_monitor.viz.settings import is_loopback

_log = logging.getLogger(__name__)

#: How long the server may take to accept connections at start [s].
START_TIMEOUT_S = 20.0

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    # A server left behind by a killed detector would keep the ports and the data.
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def exposure_warning(bind: str, web_port: int, grpc_port: int) -> Optional[str]:
    """Return the start-up warning for a non-loopback ``bind``, or None on loopback."""
    if is_loopback(bind):
        return None
    return (f'rerun_bind is {bind}: the web viewer (port {web_port}) and the gRPC data '
            f'server (port {grpc_port}) are reachable from the network, with no access '
            f'control: anyone who can reach this machine can read the probe signals, '
            f'orbits and alarms. Keep 127.0.0.1 and use an SSH tunnel instead (docs).')


class ViewerServer:
    """
    A ``rerun --serve-web`` child process bound to one address.

    Parameters
    ----------
    bind : str
        Listen address of both servers.
    web_port, grpc_port : int
        HTTP port of the web viewer and port of the gRPC server.

    Raises
    ------
    RuntimeError
        If the server does not accept connections within :data:`START_TIMEOUT_S`.

    """

    def __init__(self, bind: str, web_port: int, grpc_port: int) -> None:
        """Start the server and wait until its gRPC port accepts connections."""
        self.bind = bind
        self.web_port = int(web_port)
        self.grpc_port = int(grpc_port)
        # What this process dials: the bind address itself, or loopback for a wildcard.
        host = '127.0.0.1' if bind in ('0.0.0.0', '::', '') else bind
        if host == '::1' or (':' in host):
            host = f'[{host}]'
        self.url = f'rerun+http://{host}:{self.grpc_port}/proxy'
        self.web_url = f'http://{host}:{self.web_port}'
        args: List[str] = [sdk.cli_binary(), '--serve-web', '--bind', bind,
                           '--port', str(self.grpc_port),
                           '--web-viewer-port', str(self.web_port)]
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     preexec_fn=_die_with_parent)
        if not self._wait_ready(host.strip('[]')):
            err = self._stop_and_read()
            raise RuntimeError(f'the rerun server did not start on {bind}:{self.grpc_port}'
                               f'{": " + err if err else ""}')
        # Nothing reads stderr from here on; a full pipe must never block the server.
        self.proc.stderr.close()
        _log.info('Rerun web viewer at %s (gRPC %s)', self.web_url, self.url)

    def _wait_ready(self, host: str) -> bool:
        deadline = time.monotonic() + START_TIMEOUT_S
        family = socket.AF_INET6 if ':' in host else socket.AF_INET
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                return False
            with socket.socket(family, socket.SOCK_STREAM) as sock:
                sock.settimeout(0.5)
                if sock.connect_ex((host, self.grpc_port)) == 0:
                    return True
            time.sleep(0.05)
        return False

    def _stop_and_read(self) -> str:
        self.stop()
        try:
            text = self.proc.stderr.read().decode(errors='replace') if self.proc.stderr else ''
        except (OSError, ValueError):
            text = ''
        lines = [ln for ln in text.splitlines() if ln.strip()]
        return lines[-1][-200:] if lines else ''

    def stop(self, timeout: float = 10.0) -> None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout``)."""
        if self.proc.poll() is not None:
            return
        try:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        except ProcessLookupError:
            pass

    @property
    def pid(self) -> int:
        """Process id of the server."""
        return self.proc.pid
