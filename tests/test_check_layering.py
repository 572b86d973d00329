"""tools/check_layering.py on small fake workspaces: it must name each kind of problem, and pass
the real workspace (which `make lint` checks too)."""

from __future__ import annotations

import importlib.util
import sys
import textwrap
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_checker() -> ModuleType:
    spec = importlib.util.spec_from_file_location('check_layering', ROOT / 'tools' / 'check_layering.py')
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules['check_layering'] = module
    spec.loader.exec_module(module)
    return module


checker = load_checker()


def package(root: Path, name: str, depends: list[str], code: str, test_code: str = '') -> None:
    base = root / 'src' / name
    (base / name).mkdir(parents=True)
    (base / 'test').mkdir()
    (base / 'setup.py').write_text('')
    tags = '\n'.join(f'  <exec_depend>{d}</exec_depend>' for d in depends)
    (base / 'package.xml').write_text(f'<package format="3"><name>{name}</name>\n{tags}\n</package>\n')
    (base / name / 'module.py').write_text(textwrap.dedent(code))
    (base / 'test' / 'test_module.py').write_text(textwrap.dedent(test_code))


@pytest.fixture
def workspace(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    index = tmp_path / 'prefix' / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    for name in ('rclpy', 'std_msgs', 'cell_common', 'cell_sim', 'orchestrator', 'cell_bringup'):
        (index / name).touch()
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path / 'prefix'))
    (tmp_path / 'requirements.in').write_text('torch==2.13.0\nmcap-ros2-support\n')
    return tmp_path


def test_a_clean_workspace_passes(workspace: Path) -> None:
    package(workspace, 'cell_common', ['rclpy'], 'import os\nimport rclpy\n')
    package(workspace, 'cell_sim', ['cell_common', 'python3-numpy'],
            'import numpy\nfrom cell_common import x\nimport torch\nfrom mcap_ros2 import y\n')
    assert checker.check(workspace) == []


def test_undeclared_imports_are_named_with_their_file(workspace: Path) -> None:
    package(workspace, 'cell_common', [], 'import rclpy\n')
    package(workspace, 'cell_sim', ['cell_common'], 'def f():\n    import numpy\n    import gizmo\n',
            test_code='import std_msgs\n')
    problems = checker.check(workspace)
    assert any('cell_common/module.py: imports rclpy, not a dependency' in p for p in problems), problems
    assert any('imports numpy: declare python3-numpy' in p for p in problems), problems
    assert any('imports gizmo: neither a ROS package' in p for p in problems), problems
    assert any('test_module.py: imports std_msgs, not a test dependency' in p for p in problems), problems


def test_a_domain_package_importing_the_bring_up_is_refused_and_the_cycle_named(workspace: Path) -> None:
    package(workspace, 'orchestrator', ['cell_bringup'], 'from cell_bringup import bag\n')
    package(workspace, 'cell_bringup', ['orchestrator'], 'import orchestrator\n')
    problems = checker.check(workspace)
    assert 'orchestrator imports cell_bringup, a package of a layer above its own' in problems, problems
    assert 'an import cycle between packages: cell_bringup -> orchestrator -> cell_bringup' in problems, problems


def test_the_real_workspace_passes() -> None:
    assert checker.check(ROOT) == []


def test_a_cycle_between_modules_is_named_even_through_an_import_inside_a_function(workspace: Path) -> None:
    package(workspace, 'cell_common', [], 'from . import other\n')
    base = workspace / 'src' / 'cell_common' / 'cell_common'
    (base / '__init__.py').write_text('')
    (base / 'other.py').write_text('def later():\n    from cell_common.module import x\n')
    problems = checker.check(workspace)
    assert problems == ['an import cycle between modules: cell_common.module -> cell_common.other -> '
                        'cell_common.module'], problems
