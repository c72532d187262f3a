# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""The node runner's handling of stop signals and of rcl's errors (in-process)."""

import _thread
import signal
import time

import pytest

from rotor_monitor.ros import runner
from rotor_monitor.ros.runner import rcl_error_line, StopSignals


class FakeClock:
    """A monotonic clock the test advances."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_first_signal_during_start_up_raises_keyboard_interrupt():
    """Before spinning, a stop signal interrupts whatever runs (imports, JIT compile)."""
    signals = StopSignals('sim', clock=FakeClock())
    with pytest.raises(KeyboardInterrupt):
        signals._on_signal(signal.SIGTERM, None)
    assert signals.stop_since == 100.0


def test_a_callback_that_does_not_return_is_interrupted():
    """While spinning, the first signal interrupts only after callback_grace_s."""
    signals = StopSignals('sim', callback_grace_s=0.3)
    signals.install()
    try:
        signals.spinning()
        start = time.monotonic()
        signals._on_signal(signal.SIGINT, None)  # returns: the callback may finish
        with pytest.raises(KeyboardInterrupt):
            while time.monotonic() - start < 30.0:  # a callback that never returns
                time.sleep(0.01)
        assert time.monotonic() - start >= 0.3
    finally:
        signals.restore()


@pytest.mark.parametrize('cancel', [True, False])
def test_a_callback_that_returns_in_time_is_not_interrupted(capsys: pytest.CaptureFixture,
                                                            cancel: bool):
    """The shutdown began before callback_grace_s: no interrupt lands in it."""
    signals = StopSignals('sim', callback_grace_s=0.1)
    signals.install()
    try:
        signals.spinning()
        signals._on_signal(signal.SIGINT, None)
        if cancel:
            signals.stopping()  # spin returned: the timer is cancelled
        else:  # the timer fired as spin returned: its interrupt arrives in the shutdown
            signals._interrupt_due = True
            signals.stopping()
            _thread.interrupt_main(signal.SIGINT)
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:  # no KeyboardInterrupt into the shutdown
            time.sleep(0.01)
    finally:
        signals.restore()
    assert capsys.readouterr().err == ''


def test_repeats_are_ignored_for_the_grace_then_end_the_process(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture):
    """While spinning the first returns; repeats within grace_s only print a line."""
    exits = []
    monkeypatch.setattr(runner.os, '_exit', exits.append)
    clock = FakeClock()
    signals = StopSignals('detector', grace_s=10.0, callback_grace_s=60.0, clock=clock)
    signals.spinning()
    assert signals._on_signal(signal.SIGINT, None) is None
    signals.restore()  # its callback timer: not needed here
    assert capsys.readouterr().err == ''
    clock.t += 9.9
    assert signals._on_signal(signal.SIGINT, None) is None
    assert signals._on_signal(signal.SIGTERM, None) is None
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[0].startswith('detector: SIGINT during the shutdown ignored')
    assert err[1].startswith('detector: SIGTERM')
    assert exits == []
    clock.t += 0.2
    signals._on_signal(signal.SIGINT, None)
    assert exits == [1]
    assert 'exiting now (status 1)' in capsys.readouterr().err


def test_signal_after_the_shutdown_began_is_a_repeat(monkeypatch: pytest.MonkeyPatch):
    """Once stopping() (spin returned by itself), no signal raises into the shutdown."""
    monkeypatch.setattr(runner.os, '_exit', pytest.fail)
    signals = StopSignals('sim', clock=FakeClock())
    signals.stopping()
    assert signals._on_signal(signal.SIGINT, None) is None


def test_install_and_restore_keep_the_previous_handlers():
    """Installed for SIGINT and SIGTERM; restore() puts the old ones back."""
    before = {s: signal.getsignal(s) for s in runner.STOP_SIGNALS}
    signals = StopSignals('sim')
    signals.install()
    try:
        for sig in runner.STOP_SIGNALS:
            assert signal.getsignal(sig) == signals._on_signal
    finally:
        signals.restore()
    assert {s: signal.getsignal(s) for s in runner.STOP_SIGNALS} == before


def test_main_from_a_test_puts_the_handlers_back():
    """A node's main() called in-process (here: --help) leaves the handlers as they were."""
    from rotor_monitor.sim.node import main
    before = {s: signal.getsignal(s) for s in runner.STOP_SIGNALS}
    assert main(['sim', '--help']) == 0
    assert {s: signal.getsignal(s) for s in runner.STOP_SIGNALS} == before


@pytest.mark.parametrize('text, line', [
    ("Failed to parse ROS arguments: Couldn't parse log level: '--log-level bogus'. Error: "
     'Argument does not use a valid severity level, at /project/src/rcl/arguments.c:1858, at '
     '/project/src/rcl/arguments.c:441',
     "Couldn't parse log level: '--log-level bogus'. Error: Argument does not use a valid "
     'severity level'),
    ("Failed to parse ROS arguments: Couldn't parse params file: '--params-file b.yaml'. "
     'Error: Sequences can only be values and not keys in params. Error at line 1\n, at '
     '/project/src/parse.c:841, at /project/src/rcl/arguments.c:415',
     "Couldn't parse params file: '--params-file b.yaml'. Error: Sequences can only be "
     'values and not keys in params. Error at line 1'),
    ("Failed to parse ROS arguments: Couldn't parse parameter override rule: '-p a:='. "
     'Error: error not set, at /project/src/rcl/arguments.c:352',
     "Couldn't parse parameter override rule: '-p a:='"),
])
def test_rcl_error_line(text: str, line: str):
    """The texts of rcl (as rclpy raises them) become one line without C source locations."""
    assert rcl_error_line(RuntimeError(text)) == line
