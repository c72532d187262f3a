"""fast_init: the records' one-step __init__ behaves as the one dataclasses generates."""

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from rotor_monitor.dsp import _fft
from rotor_monitor.dsp._records import fast_init


@dataclass(frozen=True)
class _Plain:
    a: float
    b: str = 'x'
    c: float = 2.5


@fast_init
@dataclass(frozen=True)
class _Fast:
    a: float
    b: str = 'x'
    c: float = 2.5


@fast_init
@dataclass(frozen=True)
class _Checked:
    a: float

    def __post_init__(self):
        if self.a < 0:
            raise ValueError('a < 0')


@pytest.mark.parametrize('args, kwargs', [((1.0,), {}), ((1.0, 'y'), {}),
                                          ((), {'a': 3.0, 'c': -1.0}), ((0.0, 'z', 7.0), {})])
def test_same_fields_equality_hash_and_repr_as_dataclass(args, kwargs):
    """Positional and keyword calls with defaults fill the same fields as dataclasses'."""
    p, f = _Plain(*args, **kwargs), _Fast(*args, **kwargs)
    assert dataclasses.astuple(p) == dataclasses.astuple(f)
    assert repr(f) == repr(p).replace('_Plain', '_Fast')
    assert f == _Fast(*args, **kwargs) and hash(f) == hash(_Fast(*args, **kwargs))
    assert dataclasses.replace(f, c=9.0).c == 9.0 and f.c == dataclasses.astuple(p)[2]


def test_stays_frozen_and_runs_post_init():
    """The instance stays frozen; __post_init__ still validates; bad calls still fail."""
    f = _Fast(1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.a = 2.0
    with pytest.raises(ValueError, match='a < 0'):
        _Checked(-1.0)
    with pytest.raises(TypeError):
        _Fast()
    with pytest.raises(TypeError):
        _Fast(1.0, d=3)


def test_refuses_fields_it_cannot_fill_alike():
    """A default_factory field is refused rather than filled differently."""
    with pytest.raises(TypeError, match='not a plain init field'):
        @fast_init
        @dataclass(frozen=True)
        class _Bad:
            a: list = dataclasses.field(default_factory=list)


@pytest.mark.parametrize('n', [1, 7, 1024, 1000])
def test_fft_inplace_equals_numpy_fft(n):
    """The direct pocketfft path (or its fallback) gives the DFT of any length."""
    rng = np.random.default_rng(n)
    z = rng.normal(size=n) + 1j * rng.normal(size=n)
    want = np.fft.fft(z)
    got = _fft.fft_inplace(z.copy())
    assert np.allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
    strided = np.repeat(z, 2)[::2]  # not contiguous: the public function's path
    assert np.allclose(_fft.fft_inplace(strided), want, rtol=0,
                       atol=1e-12 * max(1.0, np.abs(want).max()))
