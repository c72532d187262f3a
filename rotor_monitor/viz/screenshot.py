r"""
Screenshots of a recording at chosen moments, through the SDK's Viewer API.

::

    python -m rotor_monitor.viz.screenshot REC.rrd --at 14.5 -o shot.png
    python -m rotor_monitor.viz.screenshot REC.rrd --at 8 --at 14.5 -o shots/moment.png \\
        --views shots/views

A viewer is spawned headless (``--renderer vulkan --window-size 1600x1000``; on a machine
without a GPU, Mesa's lavapipe: ``apt-get install -y mesa-vulkan-drivers``), the file is
opened, the time cursor set on the ``stamp`` timeline, and the viewer saves the picture.
``--at`` is in seconds from the start of the recording (or absolute stamps with
``--absolute``).  With several ``--at``, the files are numbered ``shot.0.png``, ...
``--views DIR`` also saves each view separately (``DIR/<moment>-<view name>.png``).

The viewer's own ``--screenshot-to`` often saved a loading screen on 0.46; the Viewer API
(rerun-sdk 0.46+) waits until the viewer has loaded and painted.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
import re
import socket
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from rotor_monitor.viz import sdk
from rotor_monitor.viz.columns import TIMELINE

#: Screen size of the pictures (the size the monitoring screen is laid out for).
WINDOW_SIZE = '1600x1000'

#: How long the viewer may take to load the recording [s].
LOAD_TIMEOUT_S = 60.0

#: How long the viewer shows its start-up notification (top right) [s].
TOAST_S = 5.0

#: How long a "view not found for screenshot" notice stays (seen: ~7 s on 0.46.1) [s].
NOTICE_S = 10.0


@dataclass
class Shot:
    """One saved picture: the moment, the whole screen and the views saved separately."""

    at_s: float
    path: Path
    views: Dict[str, Path]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def _slug(text: str) -> str:
    return re.sub(r'[^A-Za-z0-9]+', '_', text).strip('_')[:40] or 'view'


def numbered(out: Path, index: int, count: int) -> Path:
    """Return ``out`` for a single shot, ``stem.<index>.png`` for several."""
    return out if count == 1 else out.with_name(f'{out.stem}.{index}{out.suffix or ".png"}')


def _wait_loaded(viewer: Any, timeout: float) -> Any:
    deadline = time.monotonic() + timeout
    while True:
        state = viewer.get_state()
        rec = next((r for r in state.recordings if r.store_id.startswith('Recording')), None)
        stamp = None if rec is None else next(
            (t for t in rec.timelines if t.name == TIMELINE and t.end is not None), None)
        if not state.loading and stamp is not None:
            return stamp
        if time.monotonic() > deadline:
            raise RuntimeError(f'the viewer did not load the recording within {timeout:g} s')
        time.sleep(0.25)


def take(recording: Path, moments: Sequence[float], out: Path, absolute: bool = False,
         views_dir: Optional[Path] = None, size: str = WINDOW_SIZE,
         settle_s: float = 1.5) -> List[Shot]:
    """
    Save screenshots of ``recording`` at ``moments``.

    Parameters
    ----------
    recording : pathlib.Path
        The .rrd file.
    moments : sequence of float
        Times [s] from the recording's first stamp (``absolute``: stamps as logged).
    out : pathlib.Path
        PNG of the whole screen (numbered when there are several moments).
    absolute : bool
        Whether ``moments`` are absolute stamps.
    views_dir : pathlib.Path, optional
        Also save each visible view there.
    size : str
        Window size 'WxH' in logical points.
    settle_s : float
        Wall time given to the viewer to load the data of a moment before the picture.

    Returns
    -------
    list of Shot

    Raises
    ------
    RuntimeError
        If the SDK has no Viewer API (before 0.46) or the viewer fails.

    """
    rr = sdk.rr()
    if not hasattr(rr, 'Viewer'):
        raise RuntimeError(f'rerun-sdk {rr.__version__} has no Viewer API (rerun.Viewer); '
                           f'screenshots need rerun-sdk >= 0.46')
    out = out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    if views_dir is not None:
        views_dir = views_dir.resolve()
        views_dir.mkdir(parents=True, exist_ok=True)
    viewer = rr.Viewer.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                             executable_path=sdk.cli_binary(),
                             extra_args=['--renderer', 'vulkan', '--window-size', size,
                                         '--bind', '127.0.0.1'])
    shots: List[Shot] = []
    try:
        viewer.open(str(Path(recording).resolve()))
        stamp = _wait_loaded(viewer, LOAD_TIMEOUT_S)
        time.sleep(TOAST_S)  # the viewer's start-up notice covers a corner until then
        for i, at in enumerate(moments):
            _seek(viewer, stamp, at, absolute)
            time.sleep(settle_s)
            path = numbered(out, i, len(moments))
            viewer.save_screenshot(str(path))
            shots.append(Shot(float(at), path, {}))
        if views_dir is not None:
            # After the whole screens: a refused view (on a tab not shown) makes the
            # viewer post a notice that would cover a corner of the next screen.
            _save_views(viewer, stamp, shots, views_dir, absolute, settle_s)
    finally:
        viewer.quit()
    return shots


def _save_views(viewer: Any, stamp: Any, shots: List[Shot], views_dir: Path,
                absolute: bool, settle_s: float) -> None:
    # A view on a tab that is not shown cannot be captured: the viewer refuses it and posts
    # a notice in the top-right corner for ~7 s, over whatever view is captured next (the
    # cascade sits there). Which views those are is learnt by a first, discarded pass; the
    # pictures are taken once the notices have gone, and no view is refused then.
    refused = set()
    _seek(viewer, stamp, shots[0].at_s, absolute)
    time.sleep(settle_s)
    with tempfile.TemporaryDirectory(prefix='rotor_monitor_probe_') as scratch:
        for view in viewer.get_state().views:
            if view.visible:
                try:
                    viewer.save_screenshot(str(Path(scratch) / 'probe.png'),
                                           view_id=view.view_id)
                except ConnectionError:
                    refused.add(view.view_id)
    if refused:
        time.sleep(NOTICE_S)
    for shot in shots:
        _seek(viewer, stamp, shot.at_s, absolute)
        time.sleep(settle_s)
        for view in viewer.get_state().views:
            if not view.visible or view.view_id in refused:
                continue
            vp = views_dir / f'{shot.path.stem}-{_slug(view.name)}.png'
            try:
                viewer.save_screenshot(str(vp), view_id=view.view_id)
            except ConnectionError as exc:
                raise RuntimeError(f'the viewer refused view {view.name!r}: {exc}') from exc
            shot.views[view.name] = vp


def _seek(viewer: Any, stamp: Any, at_s: float, absolute: bool) -> None:
    """Put the paused time cursor at ``at_s`` (clamped to the recording)."""
    ns = int(round(float(at_s) * 1e9)) + (0 if absolute else int(stamp.start))
    ns = min(max(ns, int(stamp.start)), int(stamp.end))
    if stamp.time_type == 'timestamp':
        viewer.set_time(TIMELINE, timestamp=np.datetime64(ns, 'ns'), play_state='paused')
    else:
        viewer.set_time(TIMELINE, duration=np.timedelta64(ns, 'ns'), play_state='paused')


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: see the module docstring; returns the exit status."""
    p = argparse.ArgumentParser(prog='python -m rotor_monitor.viz.screenshot',
                                description='Screenshots of a rotor_monitor recording at '
                                            'chosen moments (headless Rerun viewer).')
    p.add_argument('recording', type=Path, help='the .rrd file')
    p.add_argument('--at', type=float, action='append', required=True, metavar='SECONDS',
                   help='moment, in seconds from the first stamp (repeatable)')
    p.add_argument('--absolute', action='store_true', help='--at values are absolute stamps')
    p.add_argument('-o', '--output', type=Path, default=Path('shot.png'),
                   help='PNG of the whole screen (numbered for several --at)')
    p.add_argument('--views', type=Path, default=None, metavar='DIR',
                   help='also save each view separately in DIR')
    p.add_argument('--size', default=WINDOW_SIZE, help='window size WxH (default 1600x1000)')
    args = p.parse_args(argv)
    if not args.recording.is_file():
        print(f'screenshot: no such file: {args.recording}', file=sys.stderr)
        return 2
    try:
        shots = take(args.recording, args.at, args.output, args.absolute, args.views,
                     args.size)
    except RuntimeError as exc:
        print(f'screenshot: {exc}', file=sys.stderr)
        return 1
    for s in shots:
        print(f'{s.at_s:g} s -> {s.path}' + (f' (+{len(s.views)} views)' if s.views else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
