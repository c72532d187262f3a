"""
Text made from the parameter specs: ``--help`` lines, YAML files and Markdown tables.

Everything a user reads about a parameter comes from its one declaration
(:class:`~rotor_monitor.params.spec.ParamSpec`), so the help, config/*.yaml and the docs
cannot drift from the code; :mod:`rotor_monitor.params.files` says which file holds
which table, and a test checks that they are up to date.
"""

from __future__ import annotations

import textwrap
from typing import Any, Iterable, List, Sequence

from rotor_monitor.params.spec import interval_text, ParamSpec

#: Columns of YAML comment lines.
YAML_WIDTH = 99


def value_text(value: Any) -> str:
    """Return a default as YAML writes it: quoted strings, lower-case bools, floats with '.'."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        if e and '.' not in mantissa:
            # PyYAML (YAML 1.1) reads '1e-06' as a string; '1.0e-06' is a float.
            text = f'{mantissa}.0e{exponent}'
        return text
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


def range_text(spec: ParamSpec) -> str:
    """Return the allowed values: '[lo, hi]', 'one of a, b', or '' for any value."""
    if spec.choices:
        return 'one of ' + ', '.join(spec.choices)
    if spec.lo is None:
        return ''
    return interval_text(spec)


def help_lines(specs: Iterable[ParamSpec]) -> List[str]:
    """Return one ``--help`` line per parameter: default, unit, range, run time, meaning."""
    lines = []
    for p in specs:
        unit = f' [{p.unit}]' if p.unit else ''
        rng = range_text(p)
        rng = f' {rng}' if rng else ''
        rt = ' (run time)' if p.runtime else ''
        lines.append(f'  {p.name} = {p.default!r}{unit}{rng}{rt}: {p.description}')
    return lines


def yaml_text(key: str, specs: Sequence[ParamSpec], header: Sequence[str]) -> str:
    """
    Return a parameter file: header comments, then ``key: ros__parameters:``.

    Parameters
    ----------
    key : str
        Node name, or ``/**`` for every node that is given the file.
    specs : sequence of ParamSpec
        The parameters, each with a comment line (meaning, unit, range, run time).
    header : sequence of str
        Comment lines at the top (without '# ').

    Returns
    -------
    str
        The file's text.

    """
    out = [f'# {line}'.rstrip() for line in header]
    out += [f'{key}:', '  ros__parameters:']
    for p in specs:
        note = p.description + (f' [{p.unit}]' if p.unit else '')
        rng = range_text(p)
        if rng:
            note += f'; {"range " if p.lo is not None else ""}{rng}'
        if p.runtime:
            note += ' (run time)'
        out += textwrap.wrap(note, YAML_WIDTH, initial_indent='    # ',
                             subsequent_indent='    # ')
        out.append(f'    {p.name}: {value_text(p.default)}')
    return '\n'.join(out) + '\n'


def _cell(text: str) -> str:
    return text.replace('|', '\\|')


def markdown_table(specs: Sequence[ParamSpec], runtime_column: Sequence[str]) -> str:
    """
    Return a Markdown table of parameters.

    Parameters
    ----------
    specs : sequence of ParamSpec
        The rows.
    runtime_column : sequence of str
        The text of the 'run time' column of each row.

    Returns
    -------
    str
        Header, separator and one row per parameter.

    """
    rows = ['| parameter | default | unit | range | run time | meaning |',
            '|---|---|---|---|---|---|']
    for p, rt in zip(specs, runtime_column):
        rows.append(f'| `{p.name}` | {_cell(value_text(p.default))} | {p.unit or "–"} | '
                    f'{_cell(range_text(p)) or "–"} | {rt} | {_cell(p.description)} |')
    return '\n'.join(rows) + '\n'


def replace_between(text: str, begin: str, end: str, body: str) -> str:
    """
    Replace what stands between two marker lines.

    Raises
    ------
    ValueError
        If a marker is missing.

    """
    i = text.find(begin)
    j = text.find(end, i + len(begin)) if i >= 0 else -1
    if i < 0 or j < 0:
        raise ValueError(f'markers {begin!r} ... {end!r} not found')
    start = i + len(begin)
    return text[:start] + '\n' + body + text[j:]
