# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The monitoring screen rendered headless: every panel drew its data (issue 12).

A recording of a run-up into dry whip is written with the logger, rendered by a headless
viewer through ``python -m rotor_monitor.viz.screenshot``'s API, and each view's picture
is checked for the colours of its own data (pixel counts), which a loading page, an empty
view or a view of the wrong entities does not have.  Skipped where the SDK has no Viewer
API (rerun-sdk < 0.46) or no Vulkan driver is installed (mesa-vulkan-drivers).
"""

import glob
import math
import os
from pathlib import Path
from typing import Dict, Tuple

import numpy as np
import pytest

rr = pytest.importorskip('rerun')

from rotor_monitor.viz import RerunLogger, style, WindowView  # noqa: E402

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not hasattr(rr, 'Viewer'), reason='the SDK has no Viewer API'),
    pytest.mark.skipif(not (glob.glob('/usr/share/vulkan/icd.d/*.json')
                            or os.environ.get('VK_ICD_FILENAMES')),
                       reason='no Vulkan driver (apt-get install -y mesa-vulkan-drivers)'),
]

EPOCH = 1.7e9
FS = 1e4
BLOCK = 2048
CLEARANCE = 0.21e-3


def run_up(path: Path) -> float:
    """Log a run-up 600 → 3000 rpm, dry whip at the end; return the last stamp."""
    lg = RerunLogger('save', path=str(path), clearance_m=CLEARANCE, view_rate_hz=0.0,
                     trace_stride=5)
    n = 40
    stamp = EPOCH
    for k in range(n):
        rpm = 600.0 + 2400.0 * k / (n - 1)
        whip = k >= n - 8
        t = EPOCH + (k * BLOCK + np.arange(BLOCK)) / FS
        th = 2 * math.pi * rpm / 60.0 * (t - EPOCH)
        if whip:  # backward whirl at −98 Hz, several clearances wide
            z = 3.0e-3 * np.exp(-2j * math.pi * 98.0 * t) + 30e-6 * np.exp(1j * th)
        else:
            z = (60e-6 + 40e-6 * k / n) * np.exp(1j * (th - 0.02 * k)) + \
                10e-6 * np.exp(-1j * th)
        px = z.real * math.cos(math.pi / 4) + z.imag * math.sin(math.pi / 4)
        py = z.real * math.cos(3 * math.pi / 4) + z.imag * math.sin(3 * math.pi / 4)
        lg.log_block(t, px, py, np.mod(th, 2 * math.pi))
        f = np.fft.fftshift(np.fft.fftfreq(BLOCK, 1 / FS))
        amp = np.abs(np.fft.fftshift(np.fft.fft(z * np.hanning(BLOCK)))) / np.hanning(BLOCK).sum()
        level = 'ERROR' if k >= n - 5 else 'WARN' if whip or k > 10 else 'OK'
        regime = 'pure_rolling' if whip else 'forward_rub' if k > 10 else 'no_contact'
        fwd = z[-1] if not whip else 30e-6
        stamp = float(t[-1])
        lg.log_window(WindowView(
            stamp=stamp, orbit_x=z.real[-1024:], orbit_y=z.imag[-1024:], freqs_hz=f,
            amp_m=amp, regime=regime, level=level, fwd_1x=complex(fwd) * np.exp(-1j * th[-1]),
            bwd_1x=10e-6 + 0j, t_kin=t, vrel_m_s=np.where(whip, 0.0, np.sin(30 * t)),
            sticking=np.full(BLOCK, whip), confidence=0.9, tau_rel=1.0 if whip else 0.0,
            contact_fraction=1.0 if k > 10 else 0.0, whirl_hz=-98.0 if whip else rpm / 60,
            one_x_hz=rpm / 60, bf_ratio=100.0 if whip else 0.2, speed_rpm=rpm,
            critical_rpm=771.0, reason=f'{regime} ({k})', omega_ratio=rpm / 771.0,
            rolling_possible=rpm > 771.0, disagreement=rpm > 771.0 and not whip,
            max_over_clearance=float(np.max(np.abs(z))) / CLEARANCE,
            probe_pkpk_m=(float(np.ptp(px)), float(np.ptp(py))),
            backward_line=(-98.0, 3.0e-3) if whip else None,
            forward_line=(rpm / 60.0, float(abs(fwd)))))
    lg.close()
    return stamp - EPOCH


def near(img: np.ndarray, colour: Tuple[int, int, int], tol: float = 40.0) -> int:
    """Count the pixels within ``tol`` (RGB distance) of ``colour``."""
    d = img[..., :3].astype(float) - np.array(colour, dtype=float)
    return int(np.count_nonzero(np.sqrt((d ** 2).sum(axis=-1)) < tol))


#: View name prefix -> colours its data must show (each in at least MIN_PIXELS pixels).
EXPECTED: Dict[str, Tuple[Tuple[int, int, int], ...]] = {
    'Probes X / Y': (style.PROBE_X, style.PROBE_Y, style.KEYPHASOR),
    'Orbit': (style.ORBIT, style.CLEARANCE),
    'Full spectrum': (style.BACKWARD, style.FORWARD),
    'Status level': (style.LEVEL_COLOURS['ERROR'], style.LEVEL_COLOURS['WARN']),
    'Regime': (style.REGIME_COLOURS['pure_rolling'],),
    'Speed margin': (style.PROBE_X, style.CLEARANCE),
    'Orbit size / clearance': (style.ORBIT, style.ALERT, style.DANGER),
    'Average shaft position': (style.CLEARANCE, style.KEYPHASOR),
    'Direct pk-pk and 1X': (style.PROBE_X, style.PROBE_Y),
    'Bode': (style.PROBE_X, style.PROBE_Y),
    'Polar': (style.PROBE_X, style.PROBE_Y),
    'Events': (style.LEVEL_COLOURS['ERROR'],),
}
MIN_PIXELS = 20


def test_every_panel_draws_its_data_headless(tmp_path: Path) -> None:
    """At the dry-whip moment each view shows its data's colours; the cascade has rows."""
    from matplotlib.image import imread

    from rotor_monitor.viz import screenshot

    rec = tmp_path / 'runup.rrd'
    end = run_up(rec)
    shots = screenshot.take(rec, [end], tmp_path / 'screen.png', views_dir=tmp_path / 'v')
    assert len(shots) == 1
    screen = (imread(str(shots[0].path)) * 255).astype(np.uint8)
    assert screen.shape[:2] == (1000, 1600)
    views = shots[0].views
    for prefix, colours in EXPECTED.items():
        names = [n for n in views if n.startswith(prefix)]
        assert names, f'no view named {prefix}...: {sorted(views)}'
        img = (imread(str(views[names[0]])) * 255).astype(np.uint8)
        for colour in colours:
            count = near(img, colour)
            assert count >= MIN_PIXELS, f'{names[0]}: {count} pixels of {colour}'
    # The cascade: its 40 filled rows (of 120) in colours of the fixed viridis scale, from
    # the noise floor to the lines (several colours of the scale, not one flat fill).  It
    # sits in the top-right corner, where the viewer's notices appear: this also checks
    # that none covers it (a refused hidden-tab view's notice did, in some view orders).
    casc = [n for n in views if n.startswith('Cascade')]
    assert casc
    img = (imread(str(views[casc[0]])) * 255).astype(np.uint8)
    counts = [near(img, tuple(int(c) for c in rgb), 25.0)
              for rgb in style.viridis(np.linspace(0, 1, 16))]
    assert sum(counts) > 0.1 * img.shape[0] * img.shape[1], counts
    assert sum(c >= MIN_PIXELS for c in counts) >= 12, counts
