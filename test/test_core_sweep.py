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
