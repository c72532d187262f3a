"""
Where the recording goes: streams, rotated files, the server of mode 'serve'.

One ``RecordingStream`` per file or connection; mode 'save' rotates size-capped files.
"""

from __future__ import annotations

from datetime import datetime, timezone
import logging
import os
from pathlib import Path
import socket
import threading
import time
from typing import Any, Dict, List, Optional, Tuple
from urllib.parse import urlsplit
import warnings

from rotor_monitor.viz import sdk
from rotor_monitor.viz.server import exposure_warning, ViewerServer
from rotor_monitor.viz.settings import DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT, VizSettings

#: Rerun application id of the recordings (the viewer keys blueprints by it).
APPLICATION_ID = 'rotor_monitor'

#: Wall-clock period [s] of the SDK's batcher tick in mode 'save': nobody watches a file
#: live, and the SDK keeps metadata of every chunk in memory until the file is closed
#: (for its footer): fewer, larger chunks keep that small.
SAVE_FLUSH_S = 2.0

#: Longest wait [s] for the last data to reach a viewer at close (modes 'connect',
#: 'serve'), and the shorter one when the viewer is unreachable then: the SDK would wait
#: 6 s and raise, and a node must end on SIGINT within its launch's grace period.
NETWORK_FLUSH_S = 10.0
UNREACHABLE_FLUSH_S = 1.0

#: Wall-clock period [s] of the viewer reachability check in mode 'connect'.
WATCH_PERIOD_S = 2.0

_log = logging.getLogger(__name__)


def grpc_endpoint(url: str) -> Optional[Tuple[str, int]]:
    """Return (host, port) of a viewer URL such as 'rerun+http://127.0.0.1:9876/proxy'."""
    try:
        parts = urlsplit(url)
        port = parts.port or 9876
    except ValueError:
        return None
    return (parts.hostname, port) if parts.hostname else None


def is_listening(host: str, port: int, timeout_s: float = 0.3) -> bool:
    """Whether a TCP connection to ``host:port`` is accepted within ``timeout_s``."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def run_files(path: str) -> List[Path]:
    """Return the files of the run recorded at ``path``: itself and its rotations."""
    p = Path(path)
    suffix = p.suffix or '.rrd'
    found = [p] if p.exists() else []
    for q in sorted(p.parent.glob(f'{p.stem}.[0-9][0-9][0-9][0-9]{suffix}')):
        found.append(q)
    return found


def fresh_path(path: str, start: Optional[datetime] = None) -> str:
    """
    Return ``path`` if no run recorded there yet, else a name of this run's own.

    A restart never overwrites the previous recording nor mixes its rotated files with
    it: when ``path`` or one of its rotations (``name.0001.rrd``, ...) exists, this run
    records to ``name_<UTC start, YYYYMMDDTHHMMSSZ>.rrd`` (``-2``, ``-3``, ... appended
    should that exist too), and its rotations are named after that.
    """
    if not run_files(path):
        return str(path)
    p = Path(path)
    stamp = (start or datetime.now(timezone.utc)).strftime('%Y%m%dT%H%M%SZ')
    suffix = p.suffix or '.rrd'
    for k in range(1, 10000):
        name = f'{p.stem}_{stamp}' + (f'-{k}' if k > 1 else '') + suffix
        candidate = p.with_name(name)
        if not run_files(str(candidate)):
            return str(candidate)
    raise RuntimeError(f'no free recording name next to {path}')


class ViewerWatch:
    """
    Whether the viewer of mode 'connect' listens, checked every :data:`WATCH_PERIOD_S`.

    A daemon thread does the TCP check, so the caller (the detector's executor) never
    waits for a connection timeout.  ``on_reachable`` is called (in that thread) each time
    the viewer is found listening.
    """

    def __init__(self, address: str, on_reachable: Any = None) -> None:
        """Check once now, then keep checking in the background."""
        self.address = address
        self._endpoint = grpc_endpoint(address)
        self._on_reachable = on_reachable
        self.reachable = self.check()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='rerun-viewer-watch',
                                        daemon=True)
        self._thread.start()

    def check(self) -> bool:
        """Check now (False for an address that names no host)."""
        return self._endpoint is not None and is_listening(*self._endpoint)

    def _run(self) -> None:
        while not self._stop.wait(WATCH_PERIOD_S):
            self.reachable = self.check()
            if self.reachable and self._on_reachable is not None:
                self._on_reachable()

    def problem(self) -> Optional[str]:
        """Return why the viewer cannot get the data, or None while it listens."""
        if self.reachable:
            return None
        return (f'no Rerun viewer listens at {self.address}: the SDK keeps the data until '
                f'one does and drops them at exit (start one with `rerun`, or use '
                f'rerun_mode save)')

    def stop(self) -> None:
        """End the background check."""
        self._stop.set()


def rotated_path(path: str, index: int) -> str:
    """Return the name of the ``index``-th file of a rotated recording (0: ``path``)."""
    if index == 0:
        return str(path)
    p = Path(path)
    return str(p.with_name(f'{p.stem}.{index:04d}{p.suffix or ".rrd"}'))


class Sink:
    """
    The output of one logger: opens, rotates and closes its recording streams.

    Parameters
    ----------
    settings : VizSettings
        Mode, file, address, ports, bind address, size cap.
    blueprint : object
        The ``rerun.blueprint.Blueprint`` sent with every file or connection.
    recording_id : str
        Id shared by every file of the run.

    """

    def __init__(self, settings: VizSettings, blueprint: Any, recording_id: str) -> None:
        """Open the first stream (nothing in mode 'off')."""
        self.settings = settings
        self.blueprint = blueprint
        self.recording_id = recording_id
        self.files: List[str] = []  #: recording files written and kept (mode 'save')
        #: The first file of this run (mode 'save'): ``settings.path``, or a name of its own
        #: when a previous run recorded there (see :func:`fresh_path`).
        self.path: Optional[str] = None
        self.url: Optional[str] = None  #: gRPC URL of the server in mode 'serve'
        self.web_url: Optional[str] = None  #: web viewer URL in mode 'serve'
        self.server: Optional[ViewerServer] = None
        self.watch: Optional[ViewerWatch] = None  #: reachability of the viewer ('connect')
        self.warnings: List[str] = []  #: start-up warnings (also issued as warnings)
        self.rec: Any = None
        self.file_index = 0
        self._bp_holder: Dict[str, Any] = {}
        self._last_size_check = -float('inf')
        self._blocks_since_check = 0
        if settings.mode == 'serve':
            self._start_server()
        self._connected = False
        self._connect_lock = threading.Lock()
        if settings.mode == 'connect':
            self.watch = ViewerWatch(settings.address, self._connect_when_reachable)
            text = self.watch.problem()
            if text is not None:
                self.warnings.append(text)
                _log.warning(text)
        if settings.mode == 'save':
            self.path = fresh_path(settings.path)
            if self.path != str(settings.path):
                text = (f'rerun_path {settings.path} holds a previous run: this run records '
                        f'to {self.path} (nothing is overwritten)')
                self.warnings.append(text)
                _log.warning(text)
        if settings.mode != 'off':
            self._open(0)

    def _start_server(self) -> None:
        s = self.settings
        web = s.web_port or DEFAULT_WEB_PORT
        grpc = s.grpc_port or DEFAULT_GRPC_PORT
        text = exposure_warning(s.bind, web, grpc)
        if text is not None:
            self.warnings.append(text)
            warnings.warn(text, RuntimeWarning, stacklevel=4)
            _log.warning(text)
        self.server = ViewerServer(s.bind, web, grpc)
        self.url, self.web_url = self.server.url, self.server.web_url

    def _open(self, file_index: int) -> None:
        rr = sdk.rr()
        mode = self.settings.mode
        batching = sdk.batcher_kwargs(SAVE_FLUSH_S) if mode == 'save' else {}
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id, **batching)
        bp = self.blueprint
        if mode == 'save':
            target = rotated_path(self.path, file_index)
            Path(target).parent.mkdir(parents=True, exist_ok=True)
            if not sdk.save_with_blueprint_stream(self._bp_holder, rec, target, bp,
                                                  APPLICATION_ID):
                rec.save(target, default_blueprint=bp)
            self.files.append(target)
            self.file_index = file_index
        elif mode == 'spawn':
            rec.spawn(default_blueprint=bp)
        elif mode == 'connect':
            # Connected once the viewer listens (now, or when the watch finds it): until
            # then the stream keeps the data in its buffer and hands them over at connect,
            # and an SDK client never left retrying cannot hold the exit for seconds.
            self._connected = False
            if self.watch is not None and self.watch.reachable:
                self._connect(rec)
        elif mode == 'serve':
            rec.connect_grpc(self.url, default_blueprint=bp)
        self.rec = rec

    def _connect(self, rec: Any) -> None:
        with self._connect_lock:
            if not self._connected and rec is not None:
                rec.connect_grpc(self.settings.address, default_blueprint=self.blueprint)
                self._connected = True
                _log.info('Rerun: streaming to the viewer at %s', self.settings.address)

    def _connect_when_reachable(self) -> None:
        self._connect(self.rec)

    def due_for_rotation(self, pending_values: int) -> bool:
        """
        Whether the current file reached the size cap (mode 'save' with a cap only).

        Parameters
        ----------
        pending_values : int
            Values queued but not yet sent (about 16 bytes each once written).

        """
        cap = self.settings.max_file_bytes
        if self.settings.mode != 'save' or cap <= 0 or self.rec is None:
            return False
        # The size is checked every 8 blocks or 0.2 s: a stat() per block costs more.
        self._blocks_since_check += 1
        now = time.monotonic()
        if now - self._last_size_check < 0.2 and self._blocks_since_check < 8:
            return False
        self._last_size_check, self._blocks_since_check = now, 0
        try:
            size = os.path.getsize(self.files[-1])
        except OSError:
            return False
        return size + 16 * pending_values >= cap

    def rotate(self) -> None:
        """Close the current file, open the next one, delete the oldest beyond max_files."""
        self._close_stream()
        self._open(self.file_index + 1)
        while len(self.files) > self.settings.max_files:
            old = self.files.pop(0)
            try:
                os.remove(old)
            except OSError:
                pass

    def _close_stream(self) -> None:
        rec, self.rec = self.rec, None
        if rec is None:
            return
        if self.settings.mode == 'connect' and not self._connected:
            rec.disconnect()  # never connected: the buffered data had no viewer to go to
            _log.warning('Rerun: no viewer listened at %s while the node ran; its data '
                         'were not recorded', self.settings.address)
        elif self.settings.mode in ('connect', 'serve'):
            self._close_network(rec)
        else:
            try:
                rec.flush()
            finally:
                rec.disconnect()  # drops the sink: a file gets its footer and is complete
        del rec
        try:
            sdk.cleanup_orphaned_streams()
        except RuntimeError as exc:  # a network sink that never connected reports here
            _log.warning('Rerun: %s', exc)

    def _close_network(self, rec: Any) -> None:
        """Flush and disconnect within a bound: an absent viewer never blocks the exit."""
        reachable = self.watch.check() if self.watch is not None else True
        bound = NETWORK_FLUSH_S if reachable else UNREACHABLE_FLUSH_S
        errors: List[BaseException] = []

        def finish() -> None:
            try:
                sdk.flush(rec, bound)
                rec.disconnect()
            except Exception as exc:  # noqa: B902 - the SDK raises RuntimeError and others
                errors.append(exc)

        worker = threading.Thread(target=finish, name='rerun-final-flush', daemon=True)
        worker.start()
        worker.join(bound + 0.5)
        if worker.is_alive() or errors:
            why = f': {errors[0]}' if errors else f' within {bound:g} s'
            _log.warning('Rerun: the last data did not reach the viewer at %s%s',
                         self.settings.address if self.settings.mode == 'connect'
                         else self.url, why)

    def close(self) -> None:
        """Close the stream (the file is complete afterwards) and stop the server."""
        self._close_stream()
        if self.watch is not None:
            self.watch.stop()
        if self._bp_holder.pop('stream', None) is not None:
            sdk.cleanup_orphaned_streams()
        if self.server is not None:
            self.server.stop()
            self.server = None
