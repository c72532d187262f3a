"""Cheaper construction of the frozen result records built for every window."""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, TypeVar

T = TypeVar('T')


def fast_init(cls: T) -> T:
    """
    Give a frozen dataclass an ``__init__`` that fills the instance dict in one step.

    The ``__init__`` that ``dataclass(frozen=True)`` generates must bypass the blocked
    ``__setattr__`` and sets every field through ``object.__setattr__``, about 0.1 µs a
    field; the records of one window have ~90 fields, ~1x the FFT of a 1024-sample
    window.  The replacement takes the same parameters with the same defaults, stores
    them with one dict update in field order and then calls ``__post_init__`` if there
    is one: the instances compare, hash, print and stay frozen exactly as before.

    Parameters
    ----------
    cls : type
        A frozen dataclass whose fields are all init fields with plain defaults (no
        ``default_factory``, ``InitVar`` or keyword-only fields).

    Returns
    -------
    type
        ``cls`` itself, with the new ``__init__``.

    """
    params = []
    names = []
    ns: Dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init or f.kw_only or f.default_factory is not dataclasses.MISSING:
            raise TypeError(f'fast_init: field {f.name} of {cls.__name__} is not a plain '
                            f'init field')
        names.append(f.name)
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            ns[f'_default_{f.name}'] = f.default
            params.append(f'{f.name}=_default_{f.name}')
    body = '    self.__dict__.update({' + ', '.join(f'{n!r}: {n}' for n in names) + '})\n'
    if hasattr(cls, '__post_init__'):
        body += '    self.__post_init__()\n'
    src = f'def __init__(self, {", ".join(params)}):\n{body}'
    exec(src, ns)  # the same technique dataclasses uses to build __init__
    init = ns['__init__']
    init.__qualname__ = f'{cls.__qualname__}.__init__'
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls
