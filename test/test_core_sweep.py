"""Sweeps: any axes, chunks, streaming to Parquet/CSV, resume, and a local Dask cluster."""

import math

import pytest

from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.steady import classify
from rotor_monitor.core.sweep import run_sweep
from rotor_monitor.core.sweep_output import read_sweep, SweepOutputError, SweepWriter
from rotor_monitor.core.sweep_spec import ROW_COLUMNS, SweepSpec

# A small grid over three axes with a short budget (fast, and the same for every backend).
SPEC = SweepSpec(RotorParams(), {'omega': (0.3, 0.6), 'mu': (0.15, 0.3), 'zeta': (0.05, 0.08)},
                 max_time=600.0)


def same_rows(a, b):
    assert [r['point'] for r in a] == [r['point'] for r in b]
    for ra, rb in zip(a, b):
        for c in ROW_COLUMNS:
            va, vb = ra[c], rb[c]
            if isinstance(va, float) and math.isnan(va):
                assert math.isnan(vb), (c, ra, rb)
            else:
                assert va == vb, (c, ra['point'], va, vb)


@pytest.fixture(scope='module')
def serial():
    return run_sweep(SPEC, workers=1)


def test_rows_are_the_classification_of_their_grid_point(serial):
    assert len(serial) == len(SPEC) == 8
    for r in serial:
        p = SPEC.params(r['point'])
        assert (r['omega'], r['mu'], r['zeta']) == (p.omega, p.mu, p.zeta)
        one = classify(p, max_time=600.0)
        assert (r['regime'], r['tau_rel'], r['mean_radius']) == (
            one.regime, one.tau_rel, one.mean_radius)
    # The first axis varies fastest.
    assert [r['omega'] for r in serial[:2]] == [0.3, 0.6]
    assert [r['mu'] for r in serial[:4]] == [0.15, 0.15, 0.3, 0.3]


@pytest.mark.parametrize('ext', ['.parquet', '.csv'])
def test_streamed_output_reads_back_bit_identical_and_resumes(serial, tmp_path, ext):
    out = str(tmp_path / f'sweep{ext}')
    # An interrupted sweep: the first chunks are in the output, a half-written CSV line
    # after them.
    writer = SweepWriter(out)
    writer.write(serial[:3])
    writer.write(serial[3:5])
    if ext == '.csv':
        with open(out, 'a') as fh:
            fh.write('5,0.6,0.3,0.05,0.04')
    calls = []
    # The serial backend looks classify_chunk up in its own module.
    import rotor_monitor.core.sweep_backends as backends
    real = backends.classify_chunk

    def counting(task, points):
        calls.extend(points)
        return real(task, points)

    backends.classify_chunk = counting
    try:
        rows = run_sweep(SPEC, output=out, workers=1, chunk_size=2)
    finally:
        backends.classify_chunk = real
    assert sorted(calls) == [5, 6, 7]  # only the missing points
    same_rows(rows, serial)
    same_rows(read_sweep(out), serial)
    # Resuming a complete output computes nothing.
    assert run_sweep(SPEC, output=out, workers=1) == read_sweep(out)


def test_an_output_of_another_sweep_is_refused_and_kept(serial, tmp_path):
    out = str(tmp_path / 'other.csv')
    SweepWriter(out).write(serial[:2])
    before = open(out).read()
    other = SweepSpec(RotorParams(), {'omega': (0.3, 0.7), 'mu': (0.15, 0.3)}, max_time=600.0)
    with pytest.raises(SweepOutputError, match='another sweep'):
        run_sweep(other, output=out, workers=1)
    assert open(out).read() == before


def test_process_pool_rows_equal_serial(serial):
    same_rows(run_sweep(SPEC, workers=2, chunk_size=3), serial)


def test_local_dask_cluster_rows_equal_serial_and_resume_after_a_kill(serial, tmp_path):
    distributed = pytest.importorskip('distributed')
    out = str(tmp_path / 'dask.parquet')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        # Kill half-way: stop consuming after the first chunks (the generator is closed as
        # by Ctrl-C), then run again against the same output.
        real = SweepWriter.write
        written = []

        def write_then_stop(self, rows):
            real(self, rows)
            written.extend(rows)
            if len(written) >= 4:
                raise KeyboardInterrupt

        SweepWriter.write = write_then_stop
        try:
            with pytest.raises(KeyboardInterrupt):
                run_sweep(SPEC, output=out, client=client, chunk_size=2)
        finally:
            SweepWriter.write = real
        assert 4 <= len(read_sweep(out)) < len(SPEC)
        rows = run_sweep(SPEC, output=out, client=client, chunk_size=2)
    same_rows(rows, serial)
    same_rows(read_sweep(out), serial)


# Two points of this grid diverge (γ = 0.12, μ = 0.01: the integration stops near τ = 4700
# with FilippovError), the two with μ = 0.3 converge; all four in about half a second.
DIVERGING = SweepSpec(RotorParams(), {'omega': (0.07157894736842105, 0.6), 'mu': (0.01, 0.3),
                                      'gamma': (0.12,)}, max_time=5000.0)


def test_a_point_whose_integration_fails_is_a_row_and_the_sweep_goes_on(tmp_path):
    from rotor_monitor.core.simulate import FilippovError
    from rotor_monitor.core.sweep_spec import FAILED
    with pytest.raises(FilippovError, match='diverged'):
        classify(DIVERGING.params(0), max_time=5000.0)
    rows = run_sweep(DIVERGING, workers=1)
    assert [r['point'] for r in rows] == [0, 1, 2, 3]
    for r in rows[:2]:  # μ = 0.01
        assert (r['regime'], r['criterion'], r['converged']) == ('diverged', FAILED, False)
        assert 'the orbit diverged' in r['reason'] and '\n' not in r['reason']
        assert 4000 < r['tau_end'] < 5000
        assert math.isnan(r['tau_rel']) and math.isnan(r['mean_radius'])
        assert r['period'] is None and r['mu_lim'] > 0
    for r in rows[2:]:  # μ = 0.3
        assert r['converged'] and r['criterion'] != FAILED
    same_rows(run_sweep(DIVERGING, workers=2, chunk_size=1), rows)
    # Written and read back like any row; a rerun treats the failed points as done.
    for ext in ('.csv', '.parquet'):
        out = str(tmp_path / f'div{ext}')
        run_sweep(DIVERGING, output=out, workers=2, chunk_size=1)
        same_rows(read_sweep(out), rows)
        import rotor_monitor.core.sweep_backends as backends
        real = backends.classify_chunk
        calls = []
        backends.classify_chunk = lambda task, points: calls.extend(points) or []
        try:
            same_rows(run_sweep(DIVERGING, output=out, workers=1), rows)
        finally:
            backends.classify_chunk = real
        assert calls == []


def test_a_failed_point_is_the_same_row_on_a_local_dask_cluster():
    distributed = pytest.importorskip('distributed')
    serial_rows = run_sweep(DIVERGING, workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        same_rows(run_sweep(DIVERGING, client=client, chunk_size=1), serial_rows)


def test_a_filippov_error_keeps_its_kind_and_time_through_pickling():
    # As it comes back from a pool or Dask worker.
    import pickle
    from rotor_monitor.core.simulate import FilippovError
    with pytest.raises(FilippovError) as info:
        classify(DIVERGING.params(0), max_time=5000.0)
    back = pickle.loads(pickle.dumps(info.value))
    assert (type(back), str(back), back.kind) == (FilippovError, str(info.value), 'diverged')
    assert back.tau == info.value.tau and 4000 < back.tau < 5000
