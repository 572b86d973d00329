"""Fixtures of cell_bringup's unit tests (no ROS graph needed)."""

from __future__ import annotations

import os
import pathlib

import pytest

from cell_bringup.testing import make_fake_package


@pytest.fixture
def fake_prefix(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> pathlib.Path:
    """An install prefix with package ``fake_pkg`` (executables fake_node, other_node) in the index."""
    prefix = make_fake_package(tmp_path / 'prefix', executables=('fake_node', 'other_node'))
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}{os.pathsep}{os.environ.get("AMENT_PREFIX_PATH", "")}')
    return prefix


def write(path: pathlib.Path, text: str) -> pathlib.Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
