"""Every verb and flag of rotor-monitor fuzzed: exit 0, or one line on stderr; no traceback."""

import contextlib
import io
import json
import signal

from hypothesis import given, HealthCheck, settings, strategies as st
import pytest

from rotor_monitor.core import cli

NUMBERS = st.sampled_from(['0', '0.05', '0.2', '0.9', '1', '-1', '-0.0', 'nan', 'inf',
                           '-inf', '1e300', '1e-300', '', 'abc', '0x1p-3', '3e', '1_0'])
# Work-size flags get only cheap valid values (and every kind of invalid one).
SPANS = st.sampled_from(['20', '60', '0', '-5', 'nan', 'inf', 'x', ''])
AXES = st.sampled_from(['0.2', '0.3,0.5', '0.2:0.4:2', '0.1:1', 'a:b:c', '1:2:0', '1:2:1.5',
                        '0.2:0.3:1e9', 'nan', '0.1,,0.2', '', '-1', '1e300', '0.2:inf:2'])
INTS = st.sampled_from(['1', '0', '-1', '2.5', 'x', ''])
MODEL = ['--omega', '--mu', '--gamma', '--beta', '--zeta', '--r0', '--rd']


def flags(spec):
    """Draw a subset of the flags in spec (name -> value strategy or None for a switch)."""
    names = sorted(spec)
    if not names:
        return st.just([])
    return st.lists(st.sampled_from(names), unique=True, max_size=len(names)).flatmap(
        lambda chosen: st.tuples(*[st.just([n]) if spec[n] is None
                                   else spec[n].map(lambda v, n=n: [n, v]) for n in chosen]
                                 ).map(lambda parts: [x for part in parts for x in part]))


def model(with_speed=True, axes=False):
    vals = AXES if axes else NUMBERS
    return {f: vals for f in MODEL if with_speed or f != '--omega'} | {'--no-unbalance': None}


RUN = {'--start': st.sampled_from(['backward', 'forward', 'sideways']),
       '--rtol': st.sampled_from(['1e-9', '1e-6', '0', '1e-15', '-1', 'nan', 'inf']),
       '--atol': st.sampled_from(['1e-12', '0', '-1', 'nan'])}
STEADY = {'--tol': st.sampled_from(['1e-7', '1e-3', '0', '-1', 'nan', 'inf']),
          '--max-time': SPANS}


@st.composite
def argv(draw, tmp):
    verb = draw(st.sampled_from(['classify', 'critical-speed', 'simulate', 'sweep', 'figures',
                                 'nope', '--bogus']))
    out = st.sampled_from([str(tmp / 'run.csv'), str(tmp / 'run.npz'), str(tmp / 'run.txt'),
                           str(tmp / 'missing' / 'run.csv'), str(tmp)])
    spec = {}
    if verb == 'classify':
        spec = model() | RUN | STEADY | {'--json': None}
        draw_max_time = ['--max-time', '60']  # a budget that keeps the run short
    elif verb == 'critical-speed':
        spec = model(with_speed=False) | {'--json': None}
    elif verb == 'simulate':
        spec = model() | RUN | {'--t-end': SPANS, '--dt': st.sampled_from(
            ['0.1', '1', '0', '1e-9', 'nan', '-1']), '--t-start': st.sampled_from(
            ['0', '5', '-1', '1e9', 'nan']), '--output': out, '--json': None}
    elif verb == 'sweep':
        spec = model(axes=True) | STEADY | {
            '--start': RUN['--start'], '--workers': st.sampled_from(['1', '0', '-1', 'x']),
            '--chunk-size': INTS, '--scheduler': st.sampled_from(['nonsense', 'tcp//x', '']),
            '--connect-timeout': st.sampled_from(['0', '-1', 'nan']),
            '--output': st.sampled_from([str(tmp / 's.csv'), str(tmp / 's.parquet'),
                                         str(tmp / 's.txt'), str(tmp / 'missing' / 's.csv')]),
            '--json': None, '-q': None}
    elif verb == 'figures':
        spec = {'--quick': None, '--workers': INTS, '--json': None, '-q': None}
    args = [verb] + draw(flags(spec))
    if verb == 'classify' and '--max-time' not in args:
        args += draw_max_time
    if verb == 'simulate' and '--t-end' not in args:
        args += ['--t-end', '20']
    if verb == 'figures':
        args.insert(1, draw(st.sampled_from([str(tmp / 'figs'), str(tmp / 'run.csv'),
                                             str(tmp / 'missing' / 'figs')])))
    return args


class _Timeout(Exception):
    pass


def run_main(args):
    """Run cli.main in this process; return (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()

    def alarm(*_):
        raise _Timeout(f'rotor-monitor {args} ran for more than 60 s')

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(60)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = cli.main(args)
            except SystemExit as ex:
                status = ex.code if isinstance(ex.code, int) else 1
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp('fuzz')
    (d / 'run.csv').write_text('not a folder\n')
    return d


def test_every_verb_and_flag_exits_0_or_with_one_line(workdir, monkeypatch):
    monkeypatch.chdir(workdir)  # simulate's default output goes to the working folder
    # figures with valid arguments runs for minutes; its computation is tested by
    # test_figures_quick_writes_every_plot_and_table; here only what the CLI hands it.
    import rotor_monitor.core.figures as figures
    calls = []

    def fake_make_all(outdir, quick=False, workers=None, stream=None, progress=True):
        assert isinstance(outdir, str) and (workers is None or workers >= 1)
        calls.append(outdir)
        return f'{outdir}/summary.md'

    monkeypatch.setattr(figures, 'make_all', fake_make_all)

    @settings(max_examples=250, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
    @given(argv(workdir))
    def check(args):
        status, out, err = run_main(args)
        assert 'Traceback' not in err, (args, err)
        assert 'internal error' not in err, (args, err)
        if status == 0:
            if '--json' in args and '--help' not in args:
                json.loads(out)  # strict JSON (no NaN)
            return
        assert status in (1, 2), (args, status, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1, (args, err)
        if status == 1:  # only the integration itself may fail with status 1
            assert 'integration stopped' in lines[0], (args, err)

    check()
