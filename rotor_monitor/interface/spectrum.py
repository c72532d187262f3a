"""
The ``full_spectrum`` topic without ROS: layout, payload and decoder.

One sensor_msgs/PointCloud2 per analysis window: height 1, width = bins, little-endian,
``point_step`` 16, FLOAT64 fields ``frequency`` [Hz] at offset 0 and ``amplitude``
[m, 0-pk] at 8, frequencies ascending from −fs/2 (backward whirl) to +fs/2 (forward
whirl); ``header.stamp`` is the window's first sample.  The detector's core returns a
:class:`Spectrum`, :func:`rotor_monitor.interface.messages.to_message` packs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Tuple

import numpy as np

from rotor_monitor.interface.probe_stream import FRAME_ID

#: Field names with their byte offsets, and the bytes per bin.
FIELDS = (('frequency', 0), ('amplitude', 8))
POINT_STEP = 16


@dataclass
class Spectrum:
    """
    One window's full spectrum.

    Attributes
    ----------
    stamp_ns : int
        Stamp of the window's first sample [ns] (clipped to ≥ 0 when packed).
    freqs_hz, amp_m : numpy.ndarray
        Signed frequencies [Hz] (ascending) and 0-pk amplitudes [m], equal length.
    frame_id : str
        Frame of the orbit the spectrum belongs to.

    """

    stamp_ns: int
    freqs_hz: np.ndarray
    amp_m: np.ndarray
    frame_id: str = FRAME_ID

    def to_bytes(self) -> bytes:
        """Return the message data: (frequency, amplitude) pairs as little-endian float64."""
        f = np.asarray(self.freqs_hz, dtype='<f8')
        a = np.asarray(self.amp_m, dtype='<f8')
        if f.shape != a.shape or f.ndim != 1:
            raise ValueError(f'spectrum arrays differ in shape: {f.shape} vs {a.shape}')
        return np.column_stack([f, a]).tobytes()


def decode_spectrum(msg: Any) -> Tuple[np.ndarray, np.ndarray]:
    """Unpack a ``full_spectrum`` message into (frequency [Hz], amplitude [m]) arrays."""
    rec = np.frombuffer(bytes(msg.data), dtype='<f8').reshape(int(msg.width), 2)
    return rec[:, 0].copy(), rec[:, 1].copy()
