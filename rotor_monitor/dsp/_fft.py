"""The FFT used by the spectrum (scipy's pocketfft, which can work in place)."""

import numpy as np
from scipy import fft as _scipy_fft


def _direct_transform():
    """
    Return scipy's pocketfft ``c2c`` if it is importable and agrees with scipy.fft.fft.

    The transform behind scipy.fft.fft, called directly: the public function's argument
    handling (dtype, alignment, norm and workers checks, the uarray backend dispatch)
    costs ~20 % of a 1024-point transform.  It is a private module of scipy, so it is
    used only after it has given scipy.fft.fft's values on a sample here; otherwise (a
    scipy that moved or changed it) the public function is used.
    """
    try:
        from scipy.fft._pocketfft import pypocketfft
        z = np.exp(1j * np.arange(16.0) ** 1.5)
        want = _scipy_fft.fft(z)
        # (z, axes, forward, norm: 0 = none, out: in place, workers)
        got = pypocketfft.c2c(z, (0,), True, 0, z, 1)
        return pypocketfft.c2c if np.array_equal(got, want) else None
    except Exception:  # noqa: B902 - any difference of scipy's internals: the public path
        return None


_c2c = _direct_transform()


def fft_inplace(z):
    """Return the complex DFT of the 1-D array z, which it may overwrite."""
    if (_c2c is not None and type(z) is np.ndarray and z.dtype == np.complex128
            and z.ndim == 1 and z.size > 0 and z.flags.c_contiguous and z.flags.aligned):
        return _c2c(z, (0,), True, 0, z, 1)
    return _scipy_fft.fft(z, overwrite_x=True)
