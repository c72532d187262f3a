# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""DDS domains of the process-level tests and benchmarks, reserved with a lock file."""

import contextlib
import fcntl
import os
from pathlib import Path
from typing import IO, Iterator, Sequence

# DDS domains the process-level tests, the benchmarks and the soak script reserve for
# themselves; the in-process tests use 100..199 (test/conftest.py) and the demo 42. These
# lie below Linux's ephemeral port range (domain ids up to 101 are safe there).
TEST_DOMAIN_IDS = range(50, 100)
_LOCK_DIR = Path(os.environ.get('TMPDIR', '/tmp'))


@contextlib.contextmanager
def reserve_domain_id(candidates: Sequence[int] = TEST_DOMAIN_IDS) -> Iterator[int]:
    """
    Reserve a DDS domain id that no other process using this function holds.

    Several engineers and CI run the suite on one machine at the same time; an exclusive
    ``flock`` on a per-domain file keeps their process-level tests apart. The lock is
    released when the context ends (or the process dies).

    Parameters
    ----------
    candidates : sequence of int
        Domain ids to try, in order.

    Yields
    ------
    int
        The reserved domain id.

    Raises
    ------
    RuntimeError
        If every candidate is held.

    """
    start = os.getpid() % len(candidates)
    order = list(candidates[start:]) + list(candidates[:start])
    for domain_id in order:
        handle: IO[str] = open(_LOCK_DIR / f'rotor_monitor_domain_{domain_id}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield domain_id
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f'all DDS domain ids in {candidates} are in use')
