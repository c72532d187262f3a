# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""The DDS domain reservation of the process-level tests (test/support/domains.py)."""

from pathlib import Path
import subprocess
import sys

from support.domains import reserve_domain_id  # noqa: I100 - the tests' helpers


def test_domain_reservation_excludes_other_processes():
    """A reserved domain id is refused to another process until it is released."""
    probe = ('import sys; sys.path.insert(0, sys.argv[1]); '
             'from support.domains import reserve_domain_id as r\n'
             'with r([int(sys.argv[2])]) as d: print(d)')
    tests = str(Path(__file__).resolve().parent)
    with reserve_domain_id() as first, reserve_domain_id() as second:
        assert first != second
        other = subprocess.run([sys.executable, '-c', probe, tests, str(first)],
                               capture_output=True, text=True, timeout=60)
        assert other.returncode != 0 and 'in use' in other.stderr
    again = subprocess.run([sys.executable, '-c', probe, tests, str(first)],
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and again.stdout.strip() == str(first)
