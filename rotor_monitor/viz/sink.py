"""
Where the recording goes: streams, rotated files, the server of mode 'serve'.

One ``RecordingStream`` per file or connection; mode 'save' rotates size-capped files.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
import time
from typing import Any, Dict, List, Optional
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

_log = logging.getLogger(__name__)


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
        self.url: Optional[str] = None  #: gRPC URL of the server in mode 'serve'
        self.web_url: Optional[str] = None  #: web viewer URL in mode 'serve'
        self.server: Optional[ViewerServer] = None
        self.warnings: List[str] = []  #: start-up warnings (also issued as warnings)
        self.rec: Any = None
        self.file_index = 0
        self._bp_holder: Dict[str, Any] = {}
        self._last_size_check = -float('inf')
        self._blocks_since_check = 0
        if settings.mode == 'serve':
            self._start_server()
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
            target = rotated_path(self.settings.path, file_index)
            Path(target).parent.mkdir(parents=True, exist_ok=True)
            if not sdk.save_with_blueprint_stream(self._bp_holder, rec, target, bp,
                                                  APPLICATION_ID):
                rec.save(target, default_blueprint=bp)
            self.files.append(target)
            self.file_index = file_index
        elif mode == 'spawn':
            rec.spawn(default_blueprint=bp)
        elif mode == 'connect':
            rec.connect_grpc(self.settings.address, default_blueprint=bp)
        elif mode == 'serve':
            rec.connect_grpc(self.url, default_blueprint=bp)
        self.rec = rec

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
        try:
            rec.flush()
        finally:
            rec.disconnect()  # drops the sink: a file gets its footer and is complete
            del rec
            sdk.cleanup_orphaned_streams()

    def close(self) -> None:
        """Close the stream (the file is complete afterwards) and stop the server."""
        self._close_stream()
        if self._bp_holder.pop('stream', None) is not None:
            sdk.cleanup_orphaned_streams()
        if self.server is not None:
            self.server.stop()
            self.server = None
