"""Every executable of the workspace starts, shows its declared interfaces, and exits 0 on a signal."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import pytest
import yaml
from cell_msgs.msg import CellState, GprStatus
from cell_msgs.srv import GprInfo, GprPredict
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python

from cell_bringup.ament import find_executable, resolve_path
from cell_bringup.errors import GraphTimeoutError
from cell_bringup.graph import GraphProbe
from cell_bringup.process import child_environment
from cell_bringup.testing import GraphHarness

NS = '/cell'
SENSOR = 'cell_msgs/msg/SensorBlock'
STATUS = 'cell_msgs/msg/RobotStatus'

# (package, executable) -> the interfaces it must show, fully qualified in /cell.
EXPECTED: dict[tuple[str, str], dict[str, dict[str, str]]] = {
    ('cell_sim', 'sim_clock'): {
        'publishers': {'/clock': 'rosgraph_msgs/msg/Clock'}},
    ('cell_sim', 'master_robot'): {
        'publishers': {f'{NS}/master_robot/joint_states': 'sensor_msgs/msg/JointState',
                       f'{NS}/master_robot/tcp_pose': 'geometry_msgs/msg/PoseStamped',
                       f'{NS}/master_robot/status': STATUS},
        'subscriptions': {f'{NS}/slave_robot/status': STATUS, f'{NS}/spindle_drive/status': STATUS},
        'action_servers': {f'{NS}/master_robot/move_to_hole': 'cell_msgs/action/MoveToHole',
                           f'{NS}/master_robot/clamp': 'cell_msgs/action/Clamp',
                           f'{NS}/master_robot/set_pivot': 'cell_msgs/action/SetPivot'}},
    ('cell_sim', 'slave_robot'): {
        'publishers': {f'{NS}/slave_robot/joint_states': 'sensor_msgs/msg/JointState',
                       f'{NS}/slave_robot/tcp_pose': 'geometry_msgs/msg/PoseStamped',
                       f'{NS}/slave_robot/status': STATUS},
        'subscriptions': {f'{NS}/master_robot/status': STATUS},
        'action_servers': {f'{NS}/slave_robot/move_to_hole': 'cell_msgs/action/MoveToHole'}},
    ('cell_sim', 'spindle_drive'): {
        'publishers': {f'{NS}/sim/hole_truth': 'cell_msgs/msg/HoleTruth',
                       f'{NS}/sim/cut_physics': 'cell_msgs/msg/SimCutPhysics',
                       f'{NS}/spindle_drive/status': STATUS},
        'subscriptions': {f'{NS}/master_robot/status': STATUS, f'{NS}/slave_robot/status': STATUS},
        'action_servers': {f'{NS}/spindle_drive/countersink': 'cell_msgs/action/Countersink'}},
    ('cell_sim', 'daq'): {
        'publishers': {f'{NS}/daq/{channel}': SENSOR for channel in
                       ('accel_z', 'accel_x', 'ae_rms', 'spindle_power', 'encoder')},
        'subscriptions': {f'{NS}/sim/cut_physics': 'cell_msgs/msg/SimCutPhysics'}},
    ('cell_sim', 'camera'): {
        'publishers': {f'{NS}/camera/image': 'sensor_msgs/msg/Image',
                       f'{NS}/camera/camera_info': 'sensor_msgs/msg/CameraInfo'},
        'subscriptions': {f'{NS}/sim/hole_truth': 'cell_msgs/msg/HoleTruth',
                          f'{NS}/master_robot/status': STATUS},
        'action_servers': {f'{NS}/camera/capture': 'cell_msgs/action/Capture'}},
    ('inspection', 'inspector'): {
        'publishers': {f'{NS}/inspector/measurement': 'cell_msgs/msg/CountersinkMeasurement'},
        'subscriptions': {f'{NS}/camera/image': 'sensor_msgs/msg/Image',
                          f'{NS}/camera/camera_info': 'sensor_msgs/msg/CameraInfo'},
        'action_servers': {f'{NS}/inspector/inspect': 'cell_msgs/action/Inspect'}},
    ('gpr_service', 'gpr'): {
        'publishers': {f'{NS}/gpr/model1/status': 'cell_msgs/msg/GprStatus',
                       f'{NS}/gpr/model2/status': 'cell_msgs/msg/GprStatus'},
        'services': {f'{NS}/gpr/predict': 'cell_msgs/srv/GprPredict',
                     f'{NS}/gpr/train': 'cell_msgs/srv/GprTrain',
                     f'{NS}/gpr/info': 'cell_msgs/srv/GprInfo',
                     f'{NS}/gpr/reset': 'cell_msgs/srv/GprReset'}},
    ('orchestrator', 'feature_extractor'): {
        'publishers': {f'{NS}/feature_extractor/features': 'cell_msgs/msg/CutFeatures'},
        'subscriptions': {f'{NS}/daq/{channel}': SENSOR for channel in
                          ('accel_z', 'accel_x', 'ae_rms', 'spindle_power', 'encoder')}},
    ('orchestrator', 'orchestrator'): {
        'publishers': {f'{NS}/orchestrator/state': 'cell_msgs/msg/CellState',
                       f'{NS}/orchestrator/hole_records': 'cell_msgs/msg/HoleRecord',
                       '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'},
        'subscriptions': {f'{NS}/feature_extractor/features': 'cell_msgs/msg/CutFeatures'},
        'services': {f'{NS}/orchestrator/{verb}': 'std_srvs/srv/Trigger'
                     for verb in ('pause', 'resume', 'abort')}
                    | {f'{NS}/orchestrator/start': 'cell_msgs/srv/StartCampaign'}},
}


def missing_interfaces(probe: GraphProbe, full_name: str, expected: dict[str, dict[str, str]]) -> list[str]:
    found = probe.node_interfaces(full_name)
    missing = []
    for kind, wanted in expected.items():
        have = getattr(found, kind)
        missing += [f'{kind} {name} [{type_name}]' for name, type_name in wanted.items()
                    if type_name not in have.get(name, [])]
    return missing


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize(('package', 'executable'), sorted(EXPECTED), ids=str)
def test_executable_starts_with_its_interfaces_and_exits_0(
        graph: GraphHarness, package: str, executable: str, signum: int) -> None:
    path = find_executable(package, executable)
    assert path.parts[-3:] == ('lib', package, executable)  # where `ros2 run` looks
    # A namespace per signal: the graph may still list the previous run's node for a while.
    namespace = f'{NS}_{signal.Signals(signum).name.lower()}'
    expected = {kind: {name.replace(f'{NS}/', f'{namespace}/', 1): type_name for name, type_name in names.items()}
                for kind, names in EXPECTED[package, executable].items()}
    process = graph.start_node(package, executable, namespace=namespace,
                               parameters=[{'use_sim_time': executable != 'sim_clock'}])
    full_name = f'{namespace}/{executable}'
    try:
        graph.probe.wait_until(lambda: not missing_interfaces(graph.probe, full_name, expected),
                               20.0, f'{full_name} shows its interfaces')
    except GraphTimeoutError:
        missing = missing_interfaces(graph.probe, full_name, expected)
        pytest.fail(f'{full_name} lacks {missing}')
    process.send_signal(signum)
    code = process.wait(timeout_s=10.0)
    graph.stop(process)  # ends it by force if it ignored the signal
    assert code == 0, f'exit code {code} after {signal.Signals(signum).name}:\n{process.output()}'
    graph.probe.wait_for_nodes_gone({full_name}, 10.0)


def test_a_killed_node_leaves_the_graph_when_its_short_lease_runs_out(graph: GraphHarness) -> None:
    # No goodbye after SIGKILL: only the lease (5 s in the cell's Fast DDS profile, 20 s by default)
    # takes the node out of the others' graphs. Measured: 4.6-4.9 s here, 19.8 s with the default.
    process = graph.start_node('cell_sim', 'sim_clock', namespace='/cell_killed')
    graph.kill(process)
    graph.probe.wait_for_nodes_gone({'/cell_killed/sim_clock'}, 10.0)


def test_cell_node_runs_a_node_like_ros2_run(probe: GraphProbe) -> None:
    cell = find_executable('cell_campaign', 'cell')
    process = subprocess.Popen(
        [str(cell), 'node', 'cell_sim', 'sim_clock', '--ros-args', '-r', '__ns:=/cell_node_test'],
        env=child_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        probe.wait_for_nodes({'/cell_node_test/sim_clock'}, 30.0)
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=15.0)
        assert process.returncode == 0, output.decode()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_cell_node_names_an_unknown_executable() -> None:
    cell = find_executable('cell_campaign', 'cell')
    done = subprocess.run([str(cell), 'node', 'cell_sim', 'no_such_node'], env=child_environment(),
                          capture_output=True, text=True, timeout=30.0, check=False)
    assert done.returncode == 2
    assert "no executable 'no_such_node'" in done.stderr and 'sim_clock' in done.stderr


def test_services_and_latched_state_answer_through_the_graph(graph: GraphHarness) -> None:
    graph.start_node('gpr_service', 'gpr', namespace=NS)
    graph.start_node('orchestrator', 'orchestrator', namespace=NS)
    state = graph.probe.latest(CellState, f'{NS}/orchestrator/state', timeout_s=10.0)
    assert state.state == CellState.IDLE
    status = graph.probe.latest(GprStatus, f'{NS}/gpr/model2/status', timeout_s=10.0)
    assert status.model_name == 'model2' and not status.ready
    info = graph.probe.call(GprInfo, f'{NS}/gpr/info', GprInfo.Request(), timeout_s=10.0)
    assert info.success and [m.model_name for m in info.models] == ['model1', 'model2']
    unknown = graph.probe.call(GprPredict, f'{NS}/gpr/predict', GprPredict.Request(model_name='model9'))
    assert not unknown.success and 'model9' in unknown.message


def test_the_cell_params_file_holds_each_nodes_own_defaults(graph: GraphHarness) -> None:
    # Its header says so; a name no node declares would be taken without a word and change nothing.
    path = resolve_path('package://cell_bringup/config/cell_params.yaml', Path.cwd())
    document = yaml.safe_load(path.read_text())
    packages = {executable: package for package, executable in EXPECTED}
    namespace = '/params'  # not the other tests' /cell, whose nodes the graph may still list
    for full_name in document:
        executable = full_name.rsplit('/', 1)[1]
        graph.start_node(packages[executable], executable, namespace=namespace,
                         parameters=[{'use_sim_time': executable != 'sim_clock'}])
    for full_name, entry in document.items():
        node, written = f'{namespace}/{full_name.rsplit("/", 1)[1]}', entry['ros__parameters']
        declared = graph.probe.call(ListParameters, f'{node}/list_parameters', ListParameters.Request(),
                                    timeout_s=20.0, resend_after_s=2.0).result.names
        assert not set(written) - set(declared), f'{full_name} declares none of {sorted(set(written) - set(declared))}'
        answer = graph.probe.call(GetParameters, f'{node}/get_parameters',
                                  GetParameters.Request(names=list(written)), timeout_s=20.0, resend_after_s=2.0)
        assert {name: parameter_value_to_python(value) for name, value in zip(written, answer.values, strict=True)
                } == written, full_name
