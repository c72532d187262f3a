"""
Every difference between the supported rerun-sdk versions, in one place.

The project supports rerun-sdk ``>= 0.23.1, < 0.47`` (setup.py, requirements-dev.txt):
0.23.1 is the newest that runs on the numpy 1.26 of Ubuntu 24.04's apt ROS 2 Jazzy, 0.46
the newest tested.  The rest of :mod:`rotor_monitor.viz` calls the functions here instead of
testing versions or attributes itself.  The SDK is imported lazily, so that mode 'off'
never pays for it.
"""

from __future__ import annotations

import functools
import inspect
import io
import os
from pathlib import Path
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

#: Oldest rerun-sdk the package is tested with, and the first version it is not.
MIN_VERSION = (0, 23, 1)
MAX_VERSION = (0, 47, 0)


def rr() -> Any:
    """Return the ``rerun`` module (imported on first use)."""
    import rerun
    return rerun


def rrb() -> Any:
    """Return the ``rerun.blueprint`` module."""
    import rerun.blueprint
    return rerun.blueprint


def version_tuple(text: str) -> tuple:
    """Turn a version string such as '0.23.1' or '2.1.0rc1' into a tuple of three ints."""
    parts = []
    for p in (text.split('.') + ['0', '0'])[:3]:
        digits = ''
        for ch in p:
            if not ch.isdigit():
                break
            digits += ch
        parts.append(int(digits) if digits else 0)
    return tuple(parts)


def sdk_version() -> tuple:
    """Return the installed rerun-sdk version as a tuple of ints, e.g. (0, 46, 1)."""
    return version_tuple(rr().__version__)


#: rerun-sdk 0.23 converts ranges (time ranges, axis ranges, visual bounds) with
#: np.asarray(copy=...), which numpy < 2 refuses (the blueprint comes out corrupt); with
#: numpy 1.x those settings are left out and the views auto-fit.
NUMPY_COPY_OK = version_tuple(np.__version__) >= (2, 0, 0)


def _accepts(func: Any, name: str) -> bool:
    try:
        return name in inspect.signature(func).parameters
    except (TypeError, ValueError):
        return False


def batcher_kwargs(flush_s: float) -> Dict[str, Any]:
    """Return RecordingStream arguments that tick its batcher every ``flush_s`` (0.24+)."""
    r = rr()
    if hasattr(r, 'ChunkBatcherConfig'):
        return {'batcher_config': r.ChunkBatcherConfig(flush_tick=flush_s)}
    return {}


def flush(rec: Any, timeout_s: float) -> None:
    """Flush ``rec``, waiting at most ``timeout_s`` where the SDK takes a timeout (0.24+)."""
    if _accepts(rec.flush, 'timeout_sec'):
        rec.flush(timeout_sec=timeout_s)
    else:  # 0.23: the gRPC sink bounds its own flush (connect_grpc's flush_timeout_sec, 2 s)
        rec.flush()


def cleanup_orphaned_streams() -> None:
    """
    Free dropped recording streams now.

    rerun-sdk 0.41+ frees a dropped stream (its batcher threads, its file sink's chunk
    metadata) only in a sweep of orphaned recordings, which ``rr.init()`` does and a bare
    ``RecordingStream`` never gets: without one, every rotated file leaked them.
    """
    cleanup = getattr(getattr(rr(), 'bindings', None),
                      'flush_and_cleanup_orphaned_recordings', None)
    if cleanup is not None:
        cleanup()


def has_state_timeline() -> bool:
    """Whether the SDK has ``StateChange`` and ``StateTimelineView`` (0.24+)."""
    return hasattr(rr(), 'StateChange') and hasattr(rrb(), 'StateTimelineView')


def state_configuration(values: Sequence[str], labels: Sequence[str],
                        colors: Sequence[Sequence[int]]) -> Optional[Any]:
    """Return fixed state colours and labels for a state timeline (None before 0.46)."""
    cls = getattr(rr(), 'StateConfiguration', None)
    if cls is None:
        return None
    return cls(values=list(values), labels=list(labels), colors=[tuple(c) for c in colors])


def time_panel(timeline: str) -> Any:
    """
    Build the collapsed time panel on ``timeline``, following the newest data where possible.

    0.23 takes neither a timeline nor a play state; 0.24 to 0.4x take both; 0.46 dropped
    the play state from the blueprint (the viewer's ``set_time(play_state=...)`` has it).
    """
    cls = rrb().TimePanel
    kwargs: Dict[str, Any] = {'state': 'collapsed'}
    if _accepts(cls.__init__, 'timeline'):
        kwargs['timeline'] = timeline
    if _accepts(cls.__init__, 'play_state'):
        kwargs['play_state'] = 'following'
    return cls(**kwargs)


def save_with_blueprint_stream(holder: Dict[str, Any], rec: Any, target: str,
                               bp: Any, application_id: str) -> bool:
    """
    Start the file ``target`` for ``rec``, with ``bp`` sent through one reused stream.

    ``RecordingStream.save(default_blueprint=...)`` makes a new in-memory blueprint stream
    per call that rerun-sdk (0.23 to 0.46 at least) never frees: two threads and about
    1 MB per rotated file.  This does what it does with one stream kept in
    ``holder['stream']`` and refilled for each file, through the SDK's internals.

    Returns
    -------
    bool
        False (nothing done) where the internals differ; then call ``rec.save``.

    """
    r = rr()
    bindings = getattr(r, 'bindings', None)
    try:
        if holder.get('stream') is None:
            holder['stream'] = r.RecordingStream._from_native(bindings.new_blueprint(
                application_id=application_id, make_default=False,
                make_thread_default=False, default_enabled=True))
        stream = holder['stream']
        stream.set_time('blueprint', sequence=0)
        bp.to_blueprint()._log_to_stream(stream)
        storage = stream.memory_recording().storage
        bindings.save(path=str(target), default_blueprint=storage, recording=rec.to_native())
    except (AttributeError, TypeError):
        return False
    return True


def cli_binary() -> str:
    """
    Path of the ``rerun`` executable that ships with the installed SDK.

    The native binary of the ``rerun_cli`` package, not its Python launcher: a server
    started from it is one process, which a parent can stop (and which dies with it).
    """
    try:
        import rerun_cli
        exe = Path(rerun_cli.__file__).with_name('rerun')
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    except ImportError:
        pass
    return str(Path(sys.executable).with_name('rerun'))


@functools.lru_cache(maxsize=None)
def cli_supports_bind() -> bool:
    """Whether the shipped ``rerun`` executable has ``--bind`` (0.23 and 0.46 have it)."""
    import subprocess
    try:
        out = subprocess.run([cli_binary(), '--help'], capture_output=True, text=True,
                             timeout=30, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError):
        return False
    return '--bind' in out.stdout


def log_style(rec: Any, path: str, archetype: str, **fields: Any) -> None:
    """
    Log the fixed look of an entity (colours, radii, labels, draw order) once, static.

    The per-view data then goes with :func:`log_fields` alone: the SDK converts and
    sends only what changes (about a third of the cost of a full archetype per call).
    """
    rec.log(path, getattr(rr(), archetype).from_fields(**fields), static=True)


def log_fields(rec: Any, path: str, archetype: str, **fields: Any) -> None:
    """
    Log some components of an archetype at the stream's current time (see log_style).

    The values are turned into Arrow arrays here, vectorised, and handed to the SDK's
    native call (:class:`FieldEncoder`); where that is not possible, through the SDK's
    archetype (the same data, about three times the CPU per call).
    """
    key = (archetype, tuple(sorted(fields)))
    enc = _ENCODERS.get(key)
    if enc is None:
        enc = _ENCODERS[key] = FieldEncoder(archetype, key[1])
    if not enc.log(rec, path, fields):
        rec.log(path, getattr(rr(), archetype).from_fields(**fields))


#: One :class:`FieldEncoder` per (archetype, fields) logged with :func:`log_fields`.
_ENCODERS: Dict[tuple, 'FieldEncoder'] = {}


def _as_points(value: Any) -> np.ndarray:
    """Return ``value`` (points, a list of pairs) as a contiguous float32 array (n, 2)."""
    return np.ascontiguousarray(value, dtype=np.float32).reshape(-1, 2)


class FieldEncoder:
    """
    Components of one archetype built as Arrow arrays from NumPy data, logged natively.

    The SDK's ``rr.log(path, Archetype.from_fields(...))`` spends two thirds of its CPU in
    Python: validating and converting each field (a line strip's offsets in a Python loop
    over the strips), building descriptors, wrapping errors.  This builds the same Arrow
    arrays in a few vectorised calls and passes them to the native ``log_arrow_msg`` the
    SDK itself ends in (the same signature in 0.23.1 and 0.46).  The descriptors and
    Arrow types are the SDK's own, taken from a sample archetype at construction, and
    the encoder is used only if its arrays for that sample equal the SDK's: where the
    internals differ, :meth:`log` returns False and the caller takes the SDK's path.

    Parameters
    ----------
    archetype : str
        Name of the archetype in ``rerun`` (``LineStrips2D``, ``Points2D``).
    fields : sequence of str
        Its fields given to each :meth:`log`: ``strips`` (a list of (n, 2) point arrays
        or one (k, n, 2) array), ``positions`` ((n, 2) points), ``labels`` (strings) or
        ``colors`` ((n, 3) or (n, 4) uint8 RGB(A)); ``blob`` (bytes) and ``media_type``
        (a string) of an ``EncodedImage``.

    """

    _SAMPLES = {'strips': [np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[5.0, 6.0]])],
                'positions': np.array([[1.0, 2.0], [3.0, 4.0]]), 'labels': ['a', 'bc'],
                'colors': np.array([[255, 0, 10], [0, 128, 255]], dtype=np.uint8),
                'blob': b'\xff\xd8\x00\x01', 'media_type': 'image/jpeg'}

    def __init__(self, archetype: str, fields: Sequence[str]) -> None:
        """Learn the descriptors and Arrow types from a sample; check the encoding."""
        self.fields = tuple(fields)
        self._desc: Dict[str, Any] = {}
        self._type: Dict[str, Any] = {}
        self._extra: Dict[Any, Any] = {}  # the archetype's indicator (rerun-sdk < 0.24)
        self.ok = False
        try:
            self._learn(archetype)
        except Exception:  # noqa: B902 - any difference of the internals: the SDK's path
            self.ok = False

    def _learn(self, archetype: str) -> None:
        import pyarrow as pa

        r = rr()
        self._pa = pa
        self._bindings = r.bindings
        if any(f not in self._SAMPLES for f in self.fields):
            return
        sample = {f: self._SAMPLES[f] for f in self.fields}
        batches = list(getattr(r, archetype).from_fields(**sample).as_component_batches())
        want: Dict[str, Any] = {}
        for field in self.fields:
            one = list(getattr(r, archetype).from_fields(
                **{field: self._SAMPLES[field]}).as_component_batches())
            data = [b for b in one if not pa.types.is_null(b.as_arrow_array().type)]
            if len(data) != 1:
                return
            self._desc[field] = data[0].component_descriptor()
            self._type[field] = data[0].as_arrow_array().type
        for b in batches:
            arr = b.as_arrow_array()
            if pa.types.is_null(arr.type):
                self._extra[b.component_descriptor()] = arr
            else:
                want[b.component_descriptor()] = arr
        mine = self._arrays(sample)
        if mine is None or len(mine) + len(self._extra) != len(batches):
            return
        self.ok = all(d in want and want[d].equals(a) for d, a in mine.items())

    def _array(self, field: str, value: Any) -> Any:
        pa = self._pa
        t = self._type[field]
        if field == 'labels':
            return pa.array([str(v) for v in value], type=t)
        if field == 'media_type':
            return pa.array([str(value)], type=t)
        if field == 'blob':  # one blob: a list of its bytes
            data = pa.array(np.frombuffer(value, dtype=np.uint8))
            return pa.ListArray.from_arrays(pa.array([0, len(value)], type=pa.int32()), data,
                                            type=t)
        if field == 'colors':  # packed 0xRRGGBBAA, as the SDK's Color
            c = np.asarray(value, dtype=np.uint32).reshape(len(value), -1)
            alpha = c[:, 3] if c.shape[1] == 4 else np.uint32(255)
            return pa.array((c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | alpha,
                            type=t)
        if field == 'positions':
            return pa.FixedSizeListArray.from_arrays(pa.array(_as_points(value).reshape(-1)),
                                                     type=t)
        # strips: a list of (n, 2) arrays, or one (k, n, 2) array of k strips of n points
        if isinstance(value, np.ndarray) and value.ndim == 3:
            k, n = value.shape[:2]
            pts = _as_points(value)
            offsets = np.arange(0, (k + 1) * n, n, dtype=np.int32)
        elif len(value) == 1:  # one strip (orbit, trail): no concatenation, no cumsum
            pts = _as_points(value[0])
            offsets = np.array([0, len(pts)], dtype=np.int32)
        else:
            parts = [_as_points(v) for v in value]
            pts = np.concatenate(parts) if parts else np.zeros((0, 2), np.float32)
            offsets = np.zeros(len(parts) + 1, dtype=np.int32)
            np.cumsum([len(v) for v in parts], out=offsets[1:])
        inner = pa.FixedSizeListArray.from_arrays(pa.array(pts.reshape(-1)), type=t.value_type)
        return pa.ListArray.from_arrays(pa.array(offsets), inner, type=t)

    def _arrays(self, fields: Dict[str, Any]) -> Optional[Dict[Any, Any]]:
        try:
            return {self._desc[f]: self._array(f, fields[f]) for f in self.fields}
        except (KeyError, ValueError, TypeError):
            return None

    def log(self, rec: Any, path: str, fields: Dict[str, Any]) -> bool:
        """Log ``fields`` at ``path`` on ``rec``'s current time; False: use the SDK's path."""
        if not self.ok:
            return False
        arrays = self._arrays(fields)
        if arrays is None:
            return False
        arrays.update(self._extra)
        self._bindings.log_arrow_msg(path, components=arrays, static_=False,
                                     recording=rec.to_native())
        return True


#: The kinds of time columns: TimeColumn's keyword and the NumPy type of its values.
TIME_KINDS = {'timestamp': 'datetime64[ns]', 'duration': 'timedelta64[ns]', 'sequence': 'int64'}


class ScalarSender:
    """
    ``send_columns`` of ``Scalars`` with the Arrow arrays built here, sent natively.

    The same idea as :class:`FieldEncoder` for the columns of the series: the SDK's
    ``TimeColumn`` and ``Scalars.columns`` cost about 0.2 ms of Python per call, and a
    flush makes one or two calls per entity.  The descriptors and types come from the
    SDK's own columns for a sample, and the arrays built here must equal them, or
    :meth:`send` takes the SDK's path.
    """

    def __init__(self) -> None:
        """Learn the columns' descriptors and types; check the encoding on a sample."""
        self.ok = False
        try:
            self._learn()
        except Exception:  # noqa: B902 - any difference of the internals: the SDK's path
            self.ok = False

    def _learn(self) -> None:
        import pyarrow as pa

        r = rr()
        self._pa = pa
        self._bindings = r.bindings
        self._time_types = {k: r.TimeColumn('t', **{k: np.array([1, 2], dtype=v)})
                            .as_arrow_array().type for k, v in TIME_KINDS.items()}
        ok = True
        for sample in (np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.5]]), np.array([1.5, -2.0])):
            cols = list(r.Scalars.columns(scalars=sample))
            # (descriptor, type, whether it carries no data: the indicator before 0.24)
            self._cols = [(c.component_descriptor(), c.as_arrow_array().type,
                           pa.types.is_null(c.as_arrow_array().type.value_type)) for c in cols]
            mine = self._columns(sample)
            ok &= all(c.as_arrow_array().equals(mine[c.component_descriptor()]) for c in cols)
        for kind, dtype in TIME_KINDS.items():
            v = np.array([3, 1_700_000_000_000_000_000], dtype=np.int64)
            ok &= r.TimeColumn('t', **{kind: v.astype(dtype)}).as_arrow_array().equals(
                pa.array(v, type=self._time_types[kind]))
        self.ok = bool(ok)

    def _columns(self, values: np.ndarray) -> Dict[Any, Any]:
        pa = self._pa
        n = len(values)
        k = 1 if values.ndim == 1 else values.shape[1]
        data = pa.array(np.ascontiguousarray(values, dtype=np.float64).reshape(-1))
        out = {}
        for desc, t, empty in self._cols:
            if empty:
                out[desc] = pa.ListArray.from_arrays(
                    pa.array(np.zeros(n + 1, dtype=np.int32)), pa.nulls(0), type=t)
            else:
                offsets = pa.array(np.arange(0, n * k + 1, k, dtype=np.int32))
                out[desc] = pa.ListArray.from_arrays(offsets, data, type=t)
        return out

    def send(self, rec: Any, path: str, indexes: Sequence[Tuple[str, str, np.ndarray]],
             values: np.ndarray) -> None:
        """
        Send rows of scalars at ``path``.

        Parameters
        ----------
        rec : RecordingStream
            The stream.
        path : str
            Entity.
        indexes : sequence of (timeline, kind, values)
            Time columns: name, a key of :data:`TIME_KINDS`, int64 values (ns or sequence).
        values : numpy.ndarray
            (n,) or (n, k) float values, one row per time.

        """
        if not self.ok:
            r = rr()
            rec.send_columns(path, indexes=[
                r.TimeColumn(name, **{kind: np.asarray(v).astype(TIME_KINDS[kind])})
                for name, kind, v in indexes], columns=r.Scalars.columns(scalars=values))
            return
        pa = self._pa
        times = {name: pa.array(np.asarray(v, dtype=np.int64), type=self._time_types[kind])
                 for name, kind, v in indexes}
        self._bindings.send_arrow_chunk(path, timelines=times,
                                        components=self._columns(np.asarray(values)),
                                        recording=rec.to_native())


_SENDER: List[ScalarSender] = []


def send_scalars(rec: Any, path: str, indexes: Sequence[Tuple[str, str, np.ndarray]],
                 values: np.ndarray) -> None:
    """Send rows of scalars (see :meth:`ScalarSender.send`; one sender per process)."""
    if not _SENDER:
        _SENDER.append(ScalarSender())
    _SENDER[0].send(rec, path, indexes, values)


def log_jpeg(rec: Any, path: str, rgb: np.ndarray, quality: int) -> None:
    """
    Log an RGB uint8 image as a JPEG ``EncodedImage``, encoded with Pillow directly.

    ``rr.Image(rgb).compress()`` makes the same JPEG with the same Pillow call, but first
    converts the raw pixels to an Arrow buffer and back (about two thirds of its cost for
    the cascade), and ``rr.EncodedImage`` decodes the header again; the bytes go through
    :func:`log_fields` instead.  Pillow is a dependency of every supported rerun-sdk;
    without it the SDK's own path is used.
    """
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - rerun-sdk requires pillow
        rec.log(path, rr().Image(rgb).compress(jpeg_quality=quality))
        return
    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), 'RGB').save(
        out, format='JPEG', quality=quality)
    log_fields(rec, path, 'EncodedImage', blob=out.getvalue(), media_type='image/jpeg')
