"""The FFT used by the spectrum (scipy's pocketfft, which can work in place)."""

from scipy import fft as _scipy_fft


def fft_inplace(z):
    """Return the complex DFT of the 1-D array z, which it may overwrite."""
    return _scipy_fft.fft(z, overwrite_x=True)
