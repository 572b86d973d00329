"""Graph configs: which nodes to start, how, and how to judge and stop them.

A config is a YAML mapping (every key but ``nodes`` optional)::

    namespace: /cell             # default namespace of every node
    ready_timeout_s: 30          # every node must appear in the ROS graph by then
    sigint_timeout_s: 5          # shutdown: SIGINT, wait, SIGTERM, wait, SIGKILL
    sigterm_timeout_s: 5
    parameters:                  # given to every node, before its own
      - {use_sim_time: true}
    nodes:
      - package: cell_sim        # required
        executable: sim_clock    # required
        name: sim_clock          # default: the executable
        namespace: sim           # relative names join the config's namespace
        parameters:              # ROS 2 parameter files and inline mappings, in order
          - package://cell_bringup/config/cell_params.yaml
          - {real_time_factor: 1.0}
        remappings: {image: camera/image}
        arguments: []            # extra command-line arguments before --ros-args
        env: {}                  # extra environment variables
        required: false          # its exit (with respawn: its last) ends the launch with an error
        respawn: false           # restart it when it exits, with back-off
        respawn_delay_s: 1.0
        respawn_limit: 5         # restarts within a minute before the launcher gives up on it
        ready: true              # wait for it in the ROS graph

Parameter files are ROS 2 YAML (``node_name: {ros__parameters: {...}}``) and
reach the node with ``--ros-args --params-file``. File references are
``package://<pkg>/<path>`` (the package's share directory), absolute, or
relative to the config file.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
from typing import Any

import yaml

from cell_bringup.ament import find_executable, resolve_path
from cell_bringup.errors import CellError, ConfigError

# The cell's graph: what `cell run` brings up unless told otherwise.
CELL_GRAPH = 'package://cell_bringup/config/cell.yaml'
NAME_PATTERN = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
GRAPH_KEYS = {
    'namespace', 'ready_timeout_s', 'sigint_timeout_s', 'sigterm_timeout_s', 'parameters', 'nodes'}
NODE_KEYS = {
    'package', 'executable', 'name', 'namespace', 'parameters', 'remappings', 'arguments', 'env',
    'required', 'respawn', 'respawn_delay_s', 'respawn_limit', 'ready'}
ParameterValue = bool | int | float | str | list[bool] | list[int] | list[float] | list[str]
# A parameter file, or parameters given inline.
ParameterEntry = pathlib.Path | dict[str, ParameterValue]


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node of a graph, fully resolved."""

    package: str
    executable: str
    executable_path: pathlib.Path
    name: str
    namespace: str
    # Parameter files and inline parameter mappings, in the order they apply.
    parameters: tuple[ParameterEntry, ...] = ()
    remappings: tuple[tuple[str, str], ...] = ()
    arguments: tuple[str, ...] = ()
    env: tuple[tuple[str, str], ...] = ()
    required: bool = False
    respawn: bool = False
    respawn_delay_s: float = 1.0
    respawn_limit: int = 5
    ready: bool = True

    @property
    def full_name(self) -> str:
        """The node's fully qualified name, e.g. ``/cell/sim_clock``."""
        return join_namespace(self.namespace, self.name)


@dataclasses.dataclass(frozen=True)
class GraphConfig:
    """A whole graph."""

    nodes: tuple[NodeSpec, ...]
    source: pathlib.Path | None = None
    namespace: str = '/'
    ready_timeout_s: float = 30.0
    sigint_timeout_s: float = 5.0
    sigterm_timeout_s: float = 5.0


def join_namespace(namespace: str, name: str) -> str:
    """``/cell`` + ``camera`` -> ``/cell/camera``; an absolute name stays as it is."""
    if name.startswith('/'):
        return name
    return namespace.rstrip('/') + '/' + name


def _check_namespace(namespace: str, where: str) -> str:
    inner = namespace[1:] if namespace.startswith('/') else namespace
    tokens = inner.split('/') if inner else []
    if not all(NAME_PATTERN.match(token) for token in tokens):
        raise ConfigError(f'{where}: invalid namespace {namespace!r}')
    return namespace


def _number(value: Any, where: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise ConfigError(f'{where}: expected a number in [{low}, {high}], got {value!r}')
    return float(value)


def _flag(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f'{where}: expected true or false, got {value!r}')
    return value


def _parameter_value(value: Any, where: str) -> ParameterValue:
    scalar = bool | int | float | str
    if isinstance(value, scalar):
        return value
    if isinstance(value, list) and value and all(isinstance(v, scalar) for v in value):
        kinds = {type(v) for v in value}
        if len(kinds) == 1 or kinds == {int, float}:
            return value
    raise ConfigError(
        f'{where}: a ROS parameter must be a bool, int, float, string or a non-empty list of '
        f'one of them, got {value!r}')


def load_parameter_file(path: pathlib.Path, where: str) -> dict[str, Any]:
    """Read and check a ROS 2 parameter file (``node: {ros__parameters: {...}}``)."""
    if not path.is_file():
        raise ConfigError(f'{where}: parameter file {str(path)!r} {_missing(path)}')
    content = _read_yaml(path, f'{where}: parameter file')
    if not isinstance(content, dict) or not content:
        raise ConfigError(f'{where}: parameter file {str(path)!r} is not a mapping of node names')
    for node, section in content.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ConfigError(
                f'{where}: parameter file {str(path)!r}: entry {node!r} has no '
                '"ros__parameters" mapping')
    return content


def _missing(path: pathlib.Path) -> str:
    return 'is a folder, not a file' if path.is_dir() else 'does not exist'


def _read_yaml(path: pathlib.Path, what: str) -> Any:
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as error:
        raise ConfigError(f'{what} {str(path)!r} cannot be read: {error.strerror}') from error
    except UnicodeDecodeError as error:
        raise ConfigError(f'{what} {str(path)!r} is not UTF-8 text (byte {error.start}): not a YAML file') from error
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or str(error)
        raise ConfigError(f'{what} {str(path)!r} is not valid YAML{at}: {problem}') from error


def _parameters(entries: Any, where: str, base: pathlib.Path) -> list[ParameterEntry]:
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise ConfigError(f'{where}: "parameters" must be a list of files and mappings')
    resolved: list[ParameterEntry] = []
    for index, entry in enumerate(entries):
        here = f'{where}: parameters[{index}]'
        if isinstance(entry, str):
            path = resolve_path(entry, base)
            load_parameter_file(path, here)
            resolved.append(path)
        elif isinstance(entry, dict):
            inline = {}
            for key, value in entry.items():
                if not isinstance(key, str) or not key:
                    raise ConfigError(f'{here}: invalid parameter name {key!r}')
                inline[key] = _parameter_value(value, f'{here}.{key}')
            resolved.append(inline)
        else:
            raise ConfigError(f'{here}: expected a file name or a mapping, got {entry!r}')
    return resolved


def _remappings(entries: Any, where: str) -> tuple[tuple[str, str], ...]:
    if entries is None:
        return ()
    pairs: list[tuple[Any, Any]]
    if isinstance(entries, dict):
        pairs = list(entries.items())
    elif isinstance(entries, list) and all(isinstance(e, str) and ':=' in e for e in entries):
        pairs = [tuple(e.split(':=', 1)) for e in entries]
    else:
        raise ConfigError(f'{where}: "remappings" must be a mapping or a list of "from:=to"')
    for source, target in pairs:
        if not isinstance(source, str) or not isinstance(target, str) or not source or not target:
            raise ConfigError(f'{where}: invalid remapping {source!r} -> {target!r}')
    return tuple((str(s), str(t)) for s, t in pairs)


def _node(entry: Any, index: int, graph_namespace: str, shared: list[Any], base: pathlib.Path) -> NodeSpec:
    where = f'nodes[{index}]'
    if not isinstance(entry, dict):
        raise ConfigError(f'{where}: expected a mapping with "package" and "executable"')
    for key in ('package', 'executable'):
        if not isinstance(entry.get(key), str) or not entry[key]:
            raise ConfigError(f'{where}: "{key}" is required and must be a string')
    package, executable = entry['package'], entry['executable']
    where = f'{where} ({package}/{executable})'
    unknown = sorted(set(entry) - NODE_KEYS)
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {unknown} (known: {sorted(NODE_KEYS)})')
    name = entry.get('name', executable)
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ConfigError(f'{where}: invalid node name {name!r}')
    namespace = entry.get('namespace', '')
    if not isinstance(namespace, str):
        raise ConfigError(f'{where}: "namespace" must be a string')
    namespace = _check_namespace(
        join_namespace(graph_namespace, namespace) if namespace else graph_namespace, where)
    arguments = entry.get('arguments', [])
    if not isinstance(arguments, list) or not all(isinstance(a, str) for a in arguments):
        raise ConfigError(f'{where}: "arguments" must be a list of strings')
    env = entry.get('env', {})
    if not isinstance(env, dict) or not all(isinstance(k, str) for k in env):
        raise ConfigError(f'{where}: "env" must be a mapping of variable names to values')
    required = _flag(entry.get('required', False), f'{where}: required')
    respawn = _flag(entry.get('respawn', False), f'{where}: respawn')
    respawn_limit = entry.get('respawn_limit', 5)
    if isinstance(respawn_limit, bool) or not isinstance(respawn_limit, int) or not 1 <= respawn_limit <= 1000:
        raise ConfigError(f'{where}: respawn_limit must be an integer in [1, 1000], got {respawn_limit!r}')
    try:
        executable_path = find_executable(package, executable)
    except CellError as error:
        raise ConfigError(f'{where}: {error}') from error
    return NodeSpec(
        package=package,
        executable=executable,
        executable_path=executable_path,
        name=name,
        namespace=namespace,
        parameters=tuple(shared + _parameters(entry.get('parameters'), where, base)),
        remappings=_remappings(entry.get('remappings'), where),
        arguments=tuple(arguments),
        env=tuple((k, str(v)) for k, v in env.items()),
        required=required,
        respawn=respawn,
        respawn_delay_s=_number(entry.get('respawn_delay_s', 1.0), f'{where}: respawn_delay_s', 0.0, 600.0),
        respawn_limit=respawn_limit,
        ready=_flag(entry.get('ready', True), f'{where}: ready'),
    )


def parse_config(content: Any, *, base: pathlib.Path, source: pathlib.Path | None = None) -> GraphConfig:
    """Validate a config already read from YAML; files are resolved against ``base``."""
    if not isinstance(content, dict):
        raise ConfigError('a graph config must be a mapping with a "nodes" list')
    unknown = sorted(set(content) - GRAPH_KEYS)
    if unknown:
        raise ConfigError(f'unknown key(s) {unknown} (known: {sorted(GRAPH_KEYS)})')
    namespace = content.get('namespace', '/')
    if not isinstance(namespace, str) or not namespace.startswith('/'):
        raise ConfigError(f'"namespace" must be an absolute namespace, got {namespace!r}')
    namespace = _check_namespace(namespace, 'namespace')
    nodes = content.get('nodes')
    if not isinstance(nodes, list) or not nodes:
        raise ConfigError('"nodes" must be a non-empty list')
    shared = _parameters(content.get('parameters'), 'parameters', base)
    specs = tuple(_node(entry, index, namespace, shared, base) for index, entry in enumerate(nodes))
    seen: set[str] = set()
    for spec in specs:
        if spec.full_name in seen:
            raise ConfigError(f'two nodes are named {spec.full_name!r}')
        seen.add(spec.full_name)
    return GraphConfig(
        nodes=specs,
        source=source,
        namespace=namespace,
        ready_timeout_s=_number(content.get('ready_timeout_s', 30.0), 'ready_timeout_s', 0.1, 3600.0),
        sigint_timeout_s=_number(content.get('sigint_timeout_s', 5.0), 'sigint_timeout_s', 0.0, 600.0),
        sigterm_timeout_s=_number(content.get('sigterm_timeout_s', 5.0), 'sigterm_timeout_s', 0.0, 600.0),
    )


def load_config(reference: str | pathlib.Path) -> GraphConfig:
    """Read and validate a graph config file (a path or ``package://<pkg>/<path>``)."""
    path = resolve_path(str(reference), pathlib.Path.cwd())
    if not path.is_file():
        raise ConfigError(f'graph config {str(path)!r} {_missing(path)}')
    content = _read_yaml(path, 'graph config')
    try:
        return parse_config(content, base=path.parent, source=path)
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from error


def with_parameter_files(config: GraphConfig, files: list[pathlib.Path]) -> GraphConfig:
    """``config`` with these parameter files given to every node after its own; ConfigError if one is missing."""
    for file in files:
        load_parameter_file(file, '--params-file')  # a broken file is named here, not by every node dying of it
    return dataclasses.replace(config, nodes=tuple(
        dataclasses.replace(spec, parameters=(*spec.parameters, *files)) for spec in config.nodes))


def make_node_spec(
        entry: dict[str, Any], *, namespace: str = '/', base: pathlib.Path | None = None) -> NodeSpec:
    """One node spec from a mapping with the keys of a config's ``nodes`` entries."""
    return _node(entry, 0, _check_namespace(namespace, 'namespace'), [], base or pathlib.Path.cwd())
