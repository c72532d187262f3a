"""The on-disk cache of τ_rel columns: exact reuse, complete keys, the user's files kept."""

import dataclasses
import os

import numpy as np
import pytest

from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.detector.friction import FrictionSetup, FrictionTracker
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.friction import column_cache as cache_module
from rotor_monitor.friction import surrogate as surrogate_module
from rotor_monitor.friction.column_cache import ColumnCache, PREFIX
from rotor_monitor.friction.surrogate import (SURROGATE_STEADY, SurrogateConfig,
                                              TauRelColumn, TauRelSurrogate)

BASE = RotorParams()
CFG = SurrogateConfig()


def fake_column(machine, gamma, omega, config=CFG):
    """Return a column in the shape compute_column returns (no core runs)."""
    mu = np.linspace(0.1, 1.0, 7) + 1e-3 * omega
    return TauRelColumn(float(omega), float(gamma), mu, np.linspace(0.0, 1.0, 7) ** 0.5,
                        np.array([0, 1, 1, 1, 2, 2, 2], dtype=np.int8), 7)


def forbid_core(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError('the column should have come from the disk')
    monkeypatch.setattr(surrogate_module, 'compute_column', fail)


def column_of(tmp_path, k=-80, gamma=0.05):
    s = TauRelSurrogate(BASE, CFG, background=False, cache=ColumnCache(tmp_path))
    return s, s.request(gamma, k)


def test_a_restart_reads_the_column_bit_for_bit_without_core_runs(tmp_path, monkeypatch):
    s1, computed = column_of(tmp_path)              # a real column from the core
    assert (s1.cache.misses, s1.cache.stored, s1.cache.hits) == (1, 1, 0)
    forbid_core(monkeypatch)
    s2, read = column_of(tmp_path)
    assert s2.cache.hits == 1
    for name in ('mu', 'tau', 'cls'):
        a, b = getattr(computed, name), getattr(read, name)
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert (read.omega, read.gamma, read.runs) == (computed.omega, computed.gamma,
                                                   computed.runs)
    mus = np.linspace(0.0, 1.0, 2001)
    assert np.array_equal(read.evaluate(mus), computed.evaluate(mus), equal_nan=True)


def test_the_key_holds_every_input_of_the_column(tmp_path):
    cache = ColumnCache(tmp_path)

    def path(machine=BASE, gamma=0.05, omega=0.4, config=CFG, steady=SURROGATE_STEADY):
        return cache.path(cache.key(machine, gamma, omega, config, steady))

    ref = path()
    assert path() == ref and path(machine=BASE.replace(mu=0.3, omega=0.9)) == ref
    others = [path(gamma=0.05 + 1e-12), path(omega=np.nextafter(0.4, 1.0)),
              path(steady={**SURROGATE_STEADY, 'tol': 2e-5}),
              path(steady={**SURROGATE_STEADY, 'max_step': 0.1}),
              path(machine=BASE.replace(unbalance=not BASE.unbalance))]
    for f in dataclasses.fields(RotorParams):
        v = getattr(BASE, f.name)
        if f.name not in ('mu', 'gamma', 'omega') and not isinstance(v, bool):
            others.append(path(machine=BASE.replace(**{f.name: v * 1.001})))
    for f in dataclasses.fields(SurrogateConfig):
        v = getattr(CFG, f.name)
        others.append(path(config=dataclasses.replace(CFG, **{f.name: type(v)(v * 2)})))
    assert ref not in others and len(set(others)) == len(others)
    # NumPy scalars name the same column as the Python numbers they equal.
    assert path(gamma=np.float64(0.05), omega=np.float64(0.4)) == ref


def test_a_new_format_misses_the_old_files_and_leaves_them(tmp_path, monkeypatch):
    monkeypatch.setattr(surrogate_module, 'compute_column', fake_column)
    column_of(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    monkeypatch.setattr(cache_module, 'FORMAT', cache_module.FORMAT + 1)
    s, _ = column_of(tmp_path)
    assert (s.cache.hits, s.cache.stored) == (0, 1)
    assert all((tmp_path / n).read_bytes() == b for n, b in before.items())


def test_a_foreign_or_damaged_file_is_never_overwritten(tmp_path, monkeypatch):
    monkeypatch.setattr(surrogate_module, 'compute_column', fake_column)
    cache = ColumnCache(tmp_path)
    key = cache.key(BASE, 0.05, TauRelSurrogate(BASE).bin_centre(-80), CFG, SURROGATE_STEADY)
    target = cache.path(key)
    for content in (b'my own notes, not a column', None):
        if content is None:      # a valid column file of another key under this name
            other = cache.key(BASE, 0.06, 0.5, CFG, SURROGATE_STEADY)
            col = fake_column(BASE, 0.06, 0.5)
            assert cache.store(other, col.mu, col.tau, col.cls, col.runs)
            os.replace(cache.path(other), target)
            content = target.read_bytes()
        else:
            target.write_bytes(content)
        s, col = column_of(tmp_path)
        assert col is not None and s.cache.hits == 0 and s.cache.stored == 0
        assert target.read_bytes() == content
        assert s.cache.store(key, col.mu, col.tau, col.cls, col.runs) is False
        assert target.read_bytes() == content


def test_only_its_own_files_are_created_and_nothing_else_touched(tmp_path, monkeypatch):
    monkeypatch.setattr(surrogate_module, 'compute_column', fake_column)
    mine = tmp_path / 'notes.txt'
    mine.write_text('keep')
    sub = tmp_path / 'cache'
    s = TauRelSurrogate(BASE, CFG, background=True, cache=ColumnCache(sub))
    for k in (-80, -79, -80):
        s.request(0.05, k)
    assert s.wait(10)
    s.close()
    names = sorted(p.name for p in sub.iterdir())
    assert len(names) == 2 and all(n.startswith(PREFIX) and n.endswith('.npz') for n in names)
    assert mine.read_text() == 'keep' and sorted(p.name for p in tmp_path.iterdir()) == [
        'cache', 'notes.txt']


def test_a_disk_error_costs_the_cache_not_the_column(tmp_path, monkeypatch):
    monkeypatch.setattr(surrogate_module, 'compute_column', fake_column)
    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    s, col = column_of(blocker / 'cache')       # cannot be made: a file is in the way
    assert col is not None and s.cache.errors == 1 and s.cache.stored == 0
    assert blocker.read_text() == 'x'


def test_the_detector_parameter_reaches_the_tracker(tmp_path, monkeypatch):
    monkeypatch.setattr(surrogate_module, 'compute_column', fake_column)
    assert DetectorConfig().friction_cache_dir == ''
    setup = FrictionSetup.of(BASE, MachineScale(), False)
    tracker = FrictionTracker(setup, 0.2, background=False)
    assert tracker.cache is None
    tracker.close()
    cfg = DetectorConfig(friction_cache_dir=str(tmp_path))
    tracker = FrictionTracker(setup, 0.2, background=False, cache_dir=cfg.friction_cache_dir)
    try:
        assert tracker.cache is not None and tracker.cache.directory == tmp_path
    finally:
        tracker.close()


@pytest.mark.parametrize('bad', ['', '   '])
def test_an_empty_directory_name_means_no_cache(bad):
    setup = FrictionSetup.of(BASE, MachineScale(), False)
    tracker = FrictionTracker(setup, 0.2, background=False, cache_dir=bad)
    try:
        assert tracker.cache is None
    finally:
        tracker.close()
