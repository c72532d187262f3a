"""The rotor-monitor command line, run as a user runs it (a separate process)."""

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from rotor_monitor.core import analytic as an
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.simulate import simulate
from rotor_monitor.core.sweep import read_csv

REPO = Path(__file__).resolve().parents[1]


def run_cli(*args, check=True, cwd=REPO):
    """Run ``python -m rotor_monitor.core.cli`` on the source tree."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, '-m', 'rotor_monitor.core.cli', *args], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=600)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_classify_json_has_the_documented_keys_and_values():
    out = json.loads(run_cli('classify', '--omega', '0.4', '--mu', '0.2', '--gamma', '0.05',
                             '--json').stdout)
    for key in ('regime', 'tau_rel', 'whirl_frequency', 'mean_radius', 'contact_fraction'):
        assert key in out
    assert out['regime'] == 'stick_slip'
    assert 0 < out['tau_rel'] < 1
    assert out['whirl_frequency'] < 0
    assert out['contact_fraction'] == 1.0


def test_critical_speed_json_matches_eq19_and_is_null_below_mu_lim():
    out = json.loads(run_cli('critical-speed', '--mu', '0.3', '--gamma', '0.05',
                             '--json').stdout)
    assert out['omega_c'] == pytest.approx(float(an.critical_speed(0.3, gamma=0.05)))
    assert out['mu_lim'] == pytest.approx(float(an.mu_lim(0.04, 0.05, 0.05)))
    low = json.loads(run_cli('critical-speed', '--mu', '0.12', '--json').stdout)
    assert low['omega_c'] is None


@pytest.mark.parametrize('args, flag', [
    (['classify', '--mu', '-0.2'], '--mu'),
    (['classify', '--omega', 'nan'], '--omega'),
    (['classify', '--r0', '0'], '--r0'),
    (['classify', '--rd', '1.0'], '--r0/--rd'),
    (['classify', '--zeta', 'fast'], '--zeta'),
    (['critical-speed', '--gamma', 'inf'], '--gamma'),
    (['simulate', '--dt', '0'], '--dt'),
    (['simulate', '--output', 'x.txt'], '--output'),
    (['sweep', '--omega', '0.1:1'], '--omega'),
    (['sweep', '--workers', '0'], '--workers'),
])
def test_bad_values_exit_2_with_one_line_naming_the_flag(args, flag):
    proc = run_cli(*args, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert flag in lines[0]


def test_simulate_writes_what_the_core_computes(tmp_path):
    out = tmp_path / 'run.csv'
    run_cli('simulate', '--omega', '0.4', '--mu', '0.2', '--t-end', '30', '--dt', '0.05',
            '--output', str(out))
    data = np.genfromtxt(out, delimiter=',', names=True)
    ref = simulate(RotorParams(omega=0.4, mu=0.2), 30.0, 0.05)
    np.testing.assert_allclose(data['x'], ref.x, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(data['mode'], ref.mode)
    events = (tmp_path / 'run_events.csv').read_text().splitlines()
    assert events[0] == 'tau,kind,mode_after,x,y'
    assert len(events) - 1 == len(ref.events)
    npz = tmp_path / 'run.npz'
    run_cli('simulate', '--t-end', '10', '--output', str(npz))
    with np.load(npz) as z:
        assert len(z['tau']) == 1000
        assert json.loads(str(z['params']))['mu'] == 0.2


def refused(proc, name):
    """Exit 2 with one line on stderr naming the existing file."""
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and 'refusing to overwrite' in lines[0], lines
    return lines[0]


@pytest.mark.parametrize('existing, output', [
    ('traj.csv', 'traj.csv'),          # the trajectory itself, run twice
    ('t2_events.csv', 't2.csv'),       # only its events file
    ('traj.npz', 'traj.npz'),
    ('trajectory.csv', None),          # the default output, -o omitted
])
def test_simulate_refuses_to_overwrite_any_file_it_would_write(tmp_path, existing, output):
    (tmp_path / existing).write_text('user data\n')
    before = sorted(p.name for p in tmp_path.iterdir())
    args = ['simulate', '--t-end', '5'] + (['-o', output] if output else [])
    line = refused(run_cli(*args, check=False, cwd=tmp_path), existing)
    assert '--output' in line
    assert (tmp_path / existing).read_text() == 'user data\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_simulate_writes_into_a_free_name_next_to_existing_files(tmp_path):
    (tmp_path / 'other_events.csv').write_text('user data\n')
    run_cli('simulate', '--t-end', '5', '-o', 'run.csv', cwd=tmp_path)
    assert (tmp_path / 'run.csv').exists() and (tmp_path / 'run_events.csv').exists()
    assert (tmp_path / 'other_events.csv').read_text() == 'user data\n'


def test_figures_refuses_an_outdir_holding_a_file_it_would_write(tmp_path):
    from rotor_monitor.core.figures import output_files
    (tmp_path / 'notes.txt').write_text('unrelated\n')
    (tmp_path / 'summary.md').write_text('my summary\n')
    assert 'summary.md' in output_files(quick=True)
    refused(run_cli('figures', str(tmp_path), '--quick', check=False), 'summary.md')
    assert (tmp_path / 'summary.md').read_text() == 'my summary\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['notes.txt', 'summary.md']


VERBS = ('classify', 'critical-speed', 'simulate', 'sweep', 'figures', 'record-sim',
         'analyze')


def test_top_level_help_names_every_verb_in_plain_text():
    out = run_cli('--help').stdout
    description = ' '.join(out.split('positional arguments')[0].split())
    for verb in VERBS:
        assert verb in description.replace('- ', '-'), (verb, description)
    assert '``' not in out and '`' not in description


def test_every_option_and_argument_of_every_verb_has_help():
    from rotor_monitor.core.cli import build_parser
    top = build_parser()
    sub = next(a for a in top._actions if a.choices and 'sweep' in a.choices)
    assert set(sub.choices) == set(VERBS)
    missing = [f'{verb} {a.dest}' for verb, p in sub.choices.items() for a in p._actions
               if not a.help and a.dest != 'help']
    assert missing == []


@pytest.mark.parametrize('verb, flag, path', [
    (['sweep', '--omega', '0.5', '-q'], '--output', '/proc/a.csv'),
    (['sweep', '--omega', '0.5', '-q'], '--output', '/proc/a.parquet'),
    (['simulate', '--t-end', '1'], '--output', '/proc/a.csv'),
])
def test_an_output_the_system_refuses_names_the_option_and_the_path(verb, flag, path):
    proc = run_cli(*verb, flag, path, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f'{flag} {path}: cannot write' in lines[0], lines
    assert 'Errno' not in lines[0]


def test_bag_verbs_report_usage_errors_as_errors_under_python_m(tmp_path):
    # python -m runs the CLI as __main__; the bag verbs' UsageError must still be one.
    proc = run_cli('record-sim', str(tmp_path / 'b'), '-p', 'mu=abc', check=False)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == "rotor-monitor record-sim: error: -p mu: 'abc' is not a number"


def test_sweep_json_and_csv_agree(tmp_path):
    csv = tmp_path / 'sweep.csv'
    out = json.loads(run_cli('sweep', '--omega', '0.2:0.8:3', '--mu', '0.3', '--workers', '2',
                             '--output', str(csv), '--json', '-q').stdout)
    pts = out['points']
    assert [p['omega'] for p in pts] == [0.2, 0.5, 0.8]
    cols = read_csv(str(csv))
    np.testing.assert_allclose(cols['tau_rel'], [p['tau_rel'] for p in pts])
    # μ = 0.3, γ = 0.05 (paper Fig. 9): dry whip above Ω_c = 0.053, except in the dip of
    # τ_rel around Ω ≈ 0.45 where the unbalance breaks the rolling into stick–slip.
    assert [p['regime'] for p in pts] == ['pure_rolling', 'stick_slip', 'pure_rolling']


@pytest.mark.slow
def test_figures_quick_writes_every_plot_and_table(tmp_path):
    from rotor_monitor.core.figures import output_files
    (tmp_path / 'notes.txt').write_text('unrelated\n')  # an unrelated file is no obstacle
    run_cli('figures', str(tmp_path), '--quick', '--workers', '2')
    # Exactly the declared files (the ones an existing OUTDIR is checked for).
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        output_files(quick=True) + ['notes.txt'])
    for name in output_files(quick=True):
        assert (tmp_path / name).stat().st_size > 100, name
    assert (tmp_path / 'fig9_tau_rel.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    fig11 = read_csv(str(tmp_path / 'fig11_critical_speed.csv'))
    np.testing.assert_allclose(fig11['omega_c_simulated'], fig11['omega_c_analytic'],
                               rtol=1e-5)
    summary = (tmp_path / 'summary.md').read_text()
    assert '0.6478' in summary and 'stick slip' in summary


def test_help_and_analytic_verbs_load_neither_numba_nor_scipy_integrate():
    code = '\n'.join([
        'import contextlib, io, json, sys',
        'from rotor_monitor.core import cli',
        'heavy = ("numba", "scipy.integrate", "rotor_monitor.core.engine")',
        'out = {}',
        'with contextlib.redirect_stdout(io.StringIO()):',
        '    try:',
        '        cli.main(["--help"])',
        '    except SystemExit:',
        '        pass',
        '    out["help"] = [m for m in heavy if m in sys.modules]',
        '    cli.main(["critical-speed", "--mu", "0.3", "--json"])',
        '    out["critical-speed"] = [m for m in heavy if m in sys.modules]',
        '    cli.main(["classify", "--max-time", "100", "--json"])',
        '    out["classify"] = [m for m in heavy if m in sys.modules]',
        'print(json.dumps(out))'])
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, '-c', code], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert loaded['help'] == [] and loaded['critical-speed'] == []
    # The integrator loads the compiled engine where it integrates, still without
    # scipy.integrate (its DOP853 tableau is read on its own).
    assert loaded['classify'] == ['numba', 'rotor_monitor.core.engine']


def test_an_unreachable_scheduler_is_one_line_and_exit_2():
    proc = run_cli('sweep', '--omega', '0.2', '--scheduler', 'tcp://127.0.0.1:9',
                   '--connect-timeout', '1', check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and '--scheduler' in lines[0], proc.stderr
