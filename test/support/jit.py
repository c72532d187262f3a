# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Run code in a fresh interpreter and report which numba signatures it compiled (or loaded).

A warm-up is complete when, after it, the real work adds no signature to any numba
dispatcher of rotor_monitor: nothing is compiled (or loaded from the cache) on the first
real block or window.  The child imports the installed package (cwd '/'), as the nodes do.
"""

import json
import subprocess
import sys
import textwrap
from typing import Dict, Tuple

_PRELUDE = """
import json, sys
from numba.core.registry import CPUDispatcher


def signatures():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith('rotor_monitor'):
            for key, value in vars(mod).items():
                if isinstance(value, CPUDispatcher):
                    out[f'{name}.{key}'] = [str(s) for s in value.signatures]
    return out
"""


def signatures_before_and_after(warm_up: str, work: str,
                                timeout: float = 900.0) -> Tuple[Dict, Dict]:
    """
    Return the numba signatures after ``warm_up`` and after ``work`` (Python source).

    Parameters
    ----------
    warm_up, work : str
        Statements run in a fresh interpreter, one after the other.
    timeout : float
        Seconds the child may take (a first compile is slow).

    """
    code = _PRELUDE + textwrap.dedent(warm_up) + '\nbefore = signatures()\n' + \
        textwrap.dedent(work) + '\nprint(json.dumps([before, signatures()]))\n'
    out = subprocess.run([sys.executable, '-c', code], cwd='/', capture_output=True,
                         text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr
    before, after = json.loads(out.stdout.strip().splitlines()[-1])
    return before, after
