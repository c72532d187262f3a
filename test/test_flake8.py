# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""ament_flake8 over the whole package (99 columns, single quotes, google import order)."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

REPO = Path(__file__).resolve().parents[1]
# Build products (pip's in-tree build/, colcon's install/ and log/) hold copies of the
# sources; ament_flake8 itself only skips folders that start with '.' or '_'.
GENERATED = ['build', 'install', 'log', 'recordings']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch: pytest.MonkeyPatch) -> None:
    """Check the package with the default ament_flake8 configuration."""
    monkeypatch.chdir(REPO)
    excludes = [str(REPO / d) for d in GENERATED]
    rc, errors = main_with_errors(argv=['--exclude', *excludes])
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
