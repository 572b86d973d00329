"""Graph configs: what a valid config resolves to, and a clear error for every bad one."""

from __future__ import annotations

import pathlib
import textwrap

import pytest
import yaml

from cell_bringup.ament import find_executable, resolve_path
from cell_bringup.config import join_namespace, load_config
from cell_bringup.errors import ConfigError, ExecutableNotFoundError, PackageNotFoundError
from cell_bringup.process import write_inline_parameters

PARAMS = 'fake_node:\n  ros__parameters:\n    rate: 2.0\n'


def config_file(tmp_path: pathlib.Path, text: str) -> pathlib.Path:
    path = tmp_path / 'graph.yaml'
    path.write_text(textwrap.dedent(text))
    return path


def test_valid_config_resolves_names_files_and_order(
        tmp_path: pathlib.Path, fake_prefix: pathlib.Path) -> None:
    (tmp_path / 'params.yaml').write_text(PARAMS)
    config = load_config(config_file(tmp_path, '''
        namespace: /cell
        ready_timeout_s: 12
        parameters: [{use_sim_time: true}]
        nodes:
          - {package: fake_pkg, executable: fake_node, required: true,
             parameters: [params.yaml, {rate: 3.0, names: [a, b]}],
             remappings: {image: camera/image}}
          - {package: fake_pkg, executable: other_node, name: second, namespace: sub,
             respawn: true, respawn_delay_s: 0.5, ready: false, remappings: ['a:=b']}
          - {package: fake_pkg, executable: fake_node, name: absolute, namespace: /elsewhere}
    '''))
    first, second, third = config.nodes
    assert config.ready_timeout_s == 12.0
    assert first.full_name == '/cell/fake_node'
    assert first.executable_path == fake_prefix / 'lib' / 'fake_pkg' / 'fake_node'
    # Shared parameters first, then the node's own in the order written.
    assert first.parameters == ({'use_sim_time': True}, tmp_path / 'params.yaml',
                                {'rate': 3.0, 'names': ['a', 'b']})
    assert first.remappings == (('image', 'camera/image'),)
    assert first.required and not first.respawn
    assert second.full_name == '/cell/sub/second'
    assert second.respawn and second.respawn_delay_s == 0.5 and not second.ready
    assert second.remappings == (('a', 'b'),)
    assert third.full_name == '/elsewhere/absolute'


def test_default_cell_config_names_every_executable() -> None:
    config = load_config('package://cell_bringup/config/cell.yaml')
    assert {(n.package, n.executable) for n in config.nodes} == {
        ('cell_sim', 'sim_clock'), ('cell_sim', 'master_robot'), ('cell_sim', 'slave_robot'),
        ('cell_sim', 'spindle_drive'), ('cell_sim', 'daq'), ('cell_sim', 'camera'),
        ('inspection', 'inspector'), ('gpr_service', 'gpr'),
        ('orchestrator', 'feature_extractor'), ('orchestrator', 'orchestrator')}
    assert all(node.namespace == '/cell' for node in config.nodes)
    # sim_clock is the time source: its own parameter overrides the shared use_sim_time.
    sim_clock = next(n for n in config.nodes if n.executable == 'sim_clock')
    assert sim_clock.parameters[-1] == {'use_sim_time': False}


@pytest.mark.parametrize(('text', 'expected'), [
    ('[1, 2]', 'must be a mapping'),
    ('nodes: []', '"nodes" must be a non-empty list'),
    ('nodes: [{package: fake_pkg, executable: fake_node}]\ncolour: red', "unknown key(s) ['colour']"),
    ('namespace: cell\nnodes: [{package: fake_pkg, executable: fake_node}]', 'absolute namespace'),
    ('nodes: [{executable: fake_node}]', '"package" is required'),
    ('nodes: [{package: no_such_pkg, executable: fake_node}]', "package 'no_such_pkg' not found"),
    ('nodes: [{package: fake_pkg, executable: nope}]',
     "package 'fake_pkg' has no executable 'nope' (it has: fake_node, other_node)"),
    ('nodes: [{package: fake_pkg, executable: fake_node, paramters: []}]', "unknown key(s) ['paramters']"),
    ('nodes: [{package: fake_pkg, executable: fake_node, name: "bad-name"}]', "invalid node name 'bad-name'"),
    ('nodes: [{package: fake_pkg, executable: fake_node, namespace: "a//b"}]', 'invalid namespace'),
    ('nodes: [{package: fake_pkg, executable: fake_node}, {package: fake_pkg, executable: fake_node}]',
     "two nodes are named '/fake_node'"),
    ('nodes: [{package: fake_pkg, executable: fake_node, respawn: true, respawn_limit: 0}]', 'respawn_limit'),
    ('nodes: [{package: fake_pkg, executable: fake_node, respawn: true, respawn_limit: 2.5}]', 'respawn_limit'),
    ('nodes: [{package: fake_pkg, executable: fake_node, required: "yes"}]', 'expected true or false'),
    ('nodes: [{package: fake_pkg, executable: fake_node, respawn_delay_s: -1}]', 'respawn_delay_s'),
    ('nodes: [{package: fake_pkg, executable: fake_node, parameters: [missing.yaml]}]',
     'parameter file'),
    ('nodes: [{package: fake_pkg, executable: fake_node, parameters: [{rate: {a: 1}}]}]',
     'parameters[0].rate: a ROS parameter must be'),
    ('nodes: [{package: fake_pkg, executable: fake_node, parameters: [{mixed: [1, a]}]}]',
     'a ROS parameter must be'),
    ('nodes: [{package: fake_pkg, executable: fake_node, remappings: [a]}]', '"remappings" must be'),
    ('ready_timeout_s: 0\nnodes: [{package: fake_pkg, executable: fake_node}]', 'ready_timeout_s'),
    ('nodes: [{package: fake_pkg, executable: fake_node}', 'is not valid YAML at line'),
])
def test_bad_config_is_refused_with_a_clear_error(
        tmp_path: pathlib.Path, fake_prefix: pathlib.Path, text: str, expected: str) -> None:
    path = config_file(tmp_path, text)
    with pytest.raises(ConfigError) as raised:
        load_config(path)
    assert expected in str(raised.value)
    assert str(path) in str(raised.value)  # the error names the file


def test_missing_config_file_is_named(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ConfigError, match='does not exist'):
        load_config(tmp_path / 'absent.yaml')


@pytest.mark.parametrize(('content', 'expected'), [
    ('rate: 2.0\n', "entry 'rate' has no \"ros__parameters\" mapping"),
    ('fake_node: {parameters: {rate: 1}}\n', 'has no "ros__parameters" mapping'),
    ('', 'is not a mapping of node names'),
    ('fake_node: [\n', 'is not valid YAML'),
])
def test_bad_parameter_file_is_refused(
        tmp_path: pathlib.Path, fake_prefix: pathlib.Path, content: str, expected: str) -> None:
    (tmp_path / 'params.yaml').write_text(content)
    path = config_file(
        tmp_path, 'nodes: [{package: fake_pkg, executable: fake_node, parameters: [params.yaml]}]')
    with pytest.raises(ConfigError, match=r'params\.yaml') as raised:
        load_config(path)
    assert expected in str(raised.value)


def test_inline_parameter_files_are_valid_ros_yaml(tmp_path: pathlib.Path) -> None:
    path = write_inline_parameters({'rate': 2.5, 'names': ['a']}, tmp_path, 'x')
    assert yaml.safe_load(path.read_text()) == {'/**': {'ros__parameters': {'rate': 2.5, 'names': ['a']}}}
    named = write_inline_parameters({'rate': 1.0}, tmp_path, 'y', node='/cell/camera')
    assert yaml.safe_load(named.read_text()) == {'/cell/camera': {'ros__parameters': {'rate': 1.0}}}


def test_ament_lookup(fake_prefix: pathlib.Path) -> None:
    assert find_executable('fake_pkg', 'other_node') == fake_prefix / 'lib/fake_pkg/other_node'
    with pytest.raises(PackageNotFoundError, match='AMENT_PREFIX_PATH'):
        find_executable('absent_pkg', 'x')
    with pytest.raises(ExecutableNotFoundError, match='it has: fake_node, other_node'):
        find_executable('fake_pkg', 'x')
    with pytest.raises(ExecutableNotFoundError):  # a name among the package's, not a path out of it
        find_executable('fake_pkg', '../fake_pkg/other_node')
    assert resolve_path('package://fake_pkg/config/a.yaml', pathlib.Path('/base')) == (
        fake_prefix / 'share' / 'fake_pkg' / 'config' / 'a.yaml')
    assert resolve_path('rel/a.yaml', pathlib.Path('/base')) == pathlib.Path('/base/rel/a.yaml')
    with pytest.raises(ConfigError, match='expected package://<package>/<path>'):
        resolve_path('package://fake_pkg', pathlib.Path('/base'))


def test_join_namespace() -> None:
    assert join_namespace('/cell', 'camera') == '/cell/camera'
    assert join_namespace('/', 'camera') == '/camera'
    assert join_namespace('/cell', '/clock') == '/clock'
