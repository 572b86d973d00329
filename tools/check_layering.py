#!/usr/bin/env python3
"""Check the workspace's dependencies: declared, and pointing one way.

For every ament_python package under src/, the top-level modules its code imports (``import x``,
``from x import y``, also inside functions) are mapped to packages:

- a workspace or ROS package (in the ament index): it must be an ``<exec_depend>`` or ``<depend>``
  of the package.xml (a ``<test_depend>`` is enough for imports from ``test/``);
- a Python library: its rosdep key (``PYTHON_KEYS``) must be declared the same way, or, for a
  library that has no rosdep key and comes from pip, it must be in requirements.in;
- the standard library and the package itself are free.

Then the layers: cell_msgs <- cell_common <- the domain packages <- cell_bag (the bag tooling) <-
cell_view (the live view) <- cell_bringup <- cell_campaign (the application: a campaign runs on a brought-up graph).
A package may import only packages of its own layer or below, the packages of one layer may not
import each other in a cycle, and no domain package imports cell_bringup or cell_campaign. Nor may the modules of
the workspace import each other in a cycle (imports inside functions count: they hide a cycle,
they do not break it).

Exit status 0 when everything holds; otherwise 1, one line per problem.
Usage: tools/check_layering.py [ROOT]   (run in the workspace: the ament index must be set up)
"""

from __future__ import annotations

import ast
import functools
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

# Import name -> rosdep key, for the Python libraries the packages use.
PYTHON_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml', 'cv2': 'python3-opencv',
    'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm', 'pytest': 'python3-pytest',
    'setuptools': 'python3-setuptools',
}
# Import name -> its distribution in requirements.in, where the two differ (linear_operator is
# GPyTorch's own linear algebra, installed and pinned with it).
PIP_DISTRIBUTIONS = {'mcap_ros2': 'mcap_ros2_support', 'sklearn': 'scikit_learn', 'linear_operator': 'gpytorch',
                     'foxglove': 'foxglove_sdk', 'google': 'protobuf'}
# Layers from the bottom; a package may import its own layer and those below.
LAYERS = [
    {'cell_common'},
    {'cell_sim', 'inspection', 'gpr_service', 'orchestrator'},
    {'cell_bag'},
    {'cell_view'},
    {'cell_bringup'},
    {'cell_campaign'},
]


@functools.cache
def parsed(path: Path) -> ast.Module:
    """A file's syntax tree, read once for both checks."""
    return ast.parse(path.read_text(), filename=str(path))


def imported_modules(path: Path) -> set[str]:
    """Top-level names of the absolute imports of one file."""
    tree = parsed(path)
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def module_imports(path: Path, module: str) -> set[str]:
    """The dotted names ``module`` (the file at ``path``) imports, relative imports resolved; a name
    may be a module or something inside one (see :func:`module_graph`)."""
    tree = parsed(path)
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                parent = '.'.join(parts[:len(parts) - node.level + 1])
                base = f'{parent}.{base}' if base else parent
            found.add(base)
            found.update(f'{base}.{alias.name}' for alias in node.names)
    return found


def module_graph(root: Path) -> dict[str, set[str]]:
    """Which workspace module imports which (``from pkg import mod`` counts as importing pkg.mod)."""
    files = {}
    for setup in (root / 'src').glob('*/setup.py'):
        for path in (setup.parent / setup.parent.name).rglob('*.py'):
            parts = path.relative_to(setup.parent).with_suffix('').parts
            files['.'.join(parts[:-1] if parts[-1] == '__init__' else parts)] = path
    graph = {}
    for module, path in files.items():
        graph[module] = {name for name in module_imports(path, module) if name in files and name != module}
    return graph


def declared(package_xml: Path) -> tuple[set[str], set[str]]:
    """(run-time, test) dependencies of a package.xml."""
    root = ET.parse(package_xml).getroot()  # noqa: S314 (the workspace's own files)
    run = {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag) if e.text}
    test = {e.text.strip() for e in root.iter('test_depend') if e.text}
    return run, test


def ament_packages() -> set[str]:
    found: set[str] = set()
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        index = Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if index.is_dir():
            found.update(p.name for p in index.iterdir())
    return found


def pip_requirements(root: Path) -> set[str]:
    names = set()
    for line in (root / 'requirements.in').read_text().splitlines():
        requirement = line.split('#')[0].strip()
        if requirement:
            names.add(re.split(r'[<>=!~\[; ]', requirement)[0].lower().replace('-', '_'))
    return names


def layer_of(package: str) -> int | None:
    return next((i for i, layer in enumerate(LAYERS) if package in layer), None)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (as a path that starts and ends at the same node), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def undeclared(where: Path, module: str, *, owner: str, allowed: set[str], kind: str, known: set[str],
               pip: set[str]) -> str | None:
    """Why importing ``module`` from ``where`` is not declared (None if it is)."""
    if module in known:
        return None if module in allowed else (
            f'{where}: imports {module}, not a {kind}dependency in {owner}/package.xml')
    if module in PYTHON_KEYS:
        key = PYTHON_KEYS[module]
        return None if key in allowed else f'{where}: imports {module}: declare {key} in {owner}/package.xml'
    if PIP_DISTRIBUTIONS.get(module, module).lower() in pip:
        return None
    return (f'{where}: imports {module}: neither a ROS package, a known rosdep key (tools/check_layering.py) '
            f'nor in requirements.in')


def layering(uses: dict[str, set[str]]) -> list[str]:
    """The imports between workspace packages that go up a layer or close a cycle."""
    problems = []
    for name, used in sorted(uses.items()):
        for other in sorted(used):
            low, high = layer_of(name), layer_of(other)
            if low is None or high is None:
                problems.append(f'{name} -> {other}: a package without a layer (tools/check_layering.py LAYERS)')
            elif high > low:
                problems.append(f'{name} imports {other}, a package of a layer above its own')
    if cycle := find_cycle(uses):
        problems.append('an import cycle between packages: ' + ' -> '.join(cycle))
    return problems


def check(root: Path) -> list[str]:
    ros = ament_packages()
    if not ros:
        return ['no ament index found: run this inside the workspace (tools/in_workspace.sh)']
    pip = pip_requirements(root)
    stdlib = set(sys.stdlib_module_names) | {'__future__'}
    packages = sorted(p.parent for p in (root / 'src').glob('*/setup.py'))
    names = {p.name for p in packages}
    problems: list[str] = []
    uses: dict[str, set[str]] = {}
    for package in packages:
        name = package.name
        run, test = declared(package / 'package.xml')
        uses[name] = set()
        for kind, files in (('', (package / name).rglob('*.py')), ('test ', (package / 'test').rglob('*.py'))):
            for path in sorted(files):
                modules = imported_modules(path) - stdlib - {name}
                if not kind:
                    uses[name] |= modules & names
                for module in sorted(modules):
                    problem = undeclared(path.relative_to(root), module, owner=name,
                                         allowed=run | test if kind else run, kind=kind, known=names | ros, pip=pip)
                    if problem:
                        problems.append(problem)
    if cycle := find_cycle(module_graph(root)):
        problems.append('an import cycle between modules: ' + ' -> '.join(cycle))
    return problems + layering(uses)


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1])
    problems = check(root)
    for problem in problems:
        print(problem)
    print(f'{len(problems)} problem(s) in the dependencies of {root}' if problems else 'dependencies: ok')
    return 1 if problems else 0


if __name__ == '__main__':
    sys.exit(main())
