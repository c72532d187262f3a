# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""ament_pep257 (docstring conventions) over the whole package."""

from pathlib import Path

from ament_pep257.main import main
import pytest

REPO = Path(__file__).resolve().parents[1]
GENERATED = ['build', 'install', 'log', 'recordings']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch: pytest.MonkeyPatch) -> None:
    """Check the docstrings of the whole package with ament_pep257."""
    monkeypatch.chdir(REPO)
    excludes = [str(REPO / d) for d in GENERATED]
    rc = main(argv=['.', 'test', '--exclude', *excludes])
    assert rc == 0, 'Found code style errors / warnings'
