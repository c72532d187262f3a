"""The FFT used by the spectrum (scipy's pocketfft, which can work in place)."""

import numpy as np
from scipy import fft as _scipy_fft

try:
    # The transform behind scipy.fft.fft, called directly: the public function's
    # argument handling (dtype, alignment, norm and workers checks, the uarray backend
    # dispatch) costs ~20 % of a 1024-point transform.  Same transform, same values.
    from scipy.fft._pocketfft import pypocketfft as _pocketfft
except ImportError:  # pragma: no cover - a scipy that moved it: the public function
    _pocketfft = None


def fft_inplace(z):
    """Return the complex DFT of the 1-D array z, which it may overwrite."""
    if (_pocketfft is not None and type(z) is np.ndarray and z.dtype == np.complex128
            and z.ndim == 1 and z.size > 0 and z.flags.c_contiguous and z.flags.aligned):
        # (z, axes, forward, norm: 0 = none, out: in place, workers)
        return _pocketfft.c2c(z, (0,), True, 0, z, 1)
    return _scipy_fft.fft(z, overwrite_x=True)
