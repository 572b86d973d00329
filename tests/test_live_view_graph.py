"""The live view: `cell run --live` serves the running cell over Foxglove's WebSocket protocol.

A Foxglove WebSocket client (cell_view.ws_client) connects while a one-panel campaign runs,
subscribes to the camera image, the transforms, the 3D scene and the plot channels, and decodes
each by the schema the server advertised (ros2msg/CDR, protobuf, JSON); the scene's hole colours at
the end are checked against the campaign's own hole records. A topic is subscribed in ROS only
while a client watches it (what keeps an unwatched live view cheap).
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import pytest

from cell_bringup.graph import GraphProbe
from cell_bringup.testing import CellCommand, GraphHarness, free_port
from cell_campaign.report import read_holes_csv
from cell_view.scene import HoleState
from cell_view.ws_client import ClientError, FoxgloveClient

IMAGE = '/cell/camera/image'
WATCHED = [IMAGE, '/view/tf', '/view/scene', '/view/cuts', '/view/cell']
HOLES = 14


def wait_for_log(log: Path, pattern: str, timeout_s: float) -> re.Match[str]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        match = re.search(pattern, log.read_text() if log.exists() else '')
        if match:
            return match
        time.sleep(0.2)
    raise AssertionError(f'{pattern!r} not in {log} after {timeout_s:g} s')


def live_view_subscribes(probe: GraphProbe, topic: str) -> bool:
    return any(info.node_name == 'live_view' for info in probe.node.get_subscriptions_info_by_topic(topic))


def colour(value: tuple[float, float, float, float]) -> HoleState:
    return next(state for state in HoleState if state.value == value)


def expected_state(row: dict[str, Any] | None) -> HoleState:
    """A hole's state as its record in holes.csv says it."""
    if row is None:
        return HoleState.NOT_CUT
    if row['verdict'] != 'in_tolerance':
        return HoleState.OUT_OF_TOLERANCE
    if any(row.get(f'inspected{n}') for n in (1, 2, 3)):
        return HoleState.IN_TOLERANCE_INSPECTED
    return HoleState.IN_TOLERANCE_PREDICTED


def watch(command: CellCommand, client: FoxgloveClient) -> dict[str, list[Any]]:
    """Every message of the watched topics, decoded, until the campaign (and its live view) ends."""
    seen: dict[str, list[Any]] = {topic: [] for topic in WATCHED}
    try:
        while command.process.poll() is None:
            received = client.next_message(timeout_s=60.0)
            seen[received.topic].append(client.decode(received))
    except ClientError:
        pass  # the campaign ended: its graph, the live view with it, stopped
    return seen


@pytest.mark.timeout(600)
def test_a_client_sees_the_running_cell_and_its_scene_matches_the_records(ros_domain: int, tmp_path: Path) -> None:
    port = free_port()
    run_dir = tmp_path / 'run'
    command = CellCommand('run', '--panels', '1', '--holes', str(HOLES), '--initial-dataset-size', '10', '--rtf', '10',
                          '--no-raw-signals', '--campaign-id', 'live', '-o', str(run_dir), '--timeout', '500',
                          '--live', f'127.0.0.1:{port}')
    log = run_dir / 'cell.log'
    try:
        wait_for_log(log, rf'serving the cell at ws://127\.0\.0\.1:{port}', 120.0)
        wait_for_log(log, r'started campaign live', 120.0)
        with GraphProbe(domain_id=ros_domain, name='live_probe') as probe:
            time.sleep(3.0)  # the view's discovery has found the camera's topic by now
            assert not live_view_subscribes(probe, IMAGE), 'nobody watches: the image is not subscribed in ROS'
            with FoxgloveClient(f'ws://127.0.0.1:{port}') as client:
                for topic in WATCHED:
                    client.channel(topic, timeout_s=20.0)
                image_channel = client.channel(IMAGE)
                assert (image_channel.encoding, image_channel.schema_encoding, image_channel.schema_name) == \
                    ('cdr', 'ros2msg', 'sensor_msgs/msg/Image')
                assert image_channel.schema.startswith('# This message contains an uncompressed image')
                assert client.channel('/view/scene').schema_name == 'foxglove.SceneUpdate'
                assert client.channel('/view/tf').schema_name == 'foxglove.FrameTransforms'
                assert client.channel('/view/cuts').encoding == 'json'
                client.subscribe(WATCHED)
                probe.wait_until(lambda: live_view_subscribes(probe, IMAGE), 10.0,
                                 'a client watches the image: the live view subscribes to it')
                seen = watch(command, client)
        code, out = command.finish(timeout_s=120)
    finally:
        command.close()
    assert code == 0, out[-4000:] + (log.read_text()[-4000:] if log.exists() else '')

    images, transforms, scenes, cuts, cells = (seen[topic] for topic in WATCHED)
    assert images and images[0].width == 1600 and images[0].encoding == 'mono8'
    frames = {t.child_frame_id for message in transforms for t in message.transforms}
    assert {'panel', 'master_flange', 'tool_tip', 'camera', 'slave_flange'} <= frames
    assert cells[-1]['holes_done'] == HOLES
    assert any(c['std_y_mm'] is not None and c['theta_mm'] == pytest.approx(0.06) for c in cuts)

    # The last scene against the hole records of the same run.
    rows = {int(r['hole']): r for r in read_holes_csv(run_dir / 'holes.csv')}
    assert len(rows) == HOLES
    panel = next(e for e in scenes[-1].entities if e.id == 'panel')
    shown = [colour((c.color.r, c.color.g, c.color.b, c.color.a)) for c in panel.cylinders]
    for hole, state in enumerate(shown, start=1):
        expected = expected_state(rows.get(hole))
        assert state is expected, f'hole {hole}: the scene shows {state.name}, the records say {expected.name}'
    assert {HoleState.IN_TOLERANCE_INSPECTED, HoleState.NOT_CUT} <= set(shown)


def test_a_client_that_comes_later_gets_the_latched_values_too(graph: GraphHarness, probe: GraphProbe) -> None:
    # One ROS subscription serves every client: a latched message came to it once, with the first.
    from cell_msgs.msg import CellState  # noqa: PLC0415
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415
    from std_msgs.msg import String  # noqa: PLC0415

    from cell_common.qos import LATCHED_QOS  # noqa: PLC0415
    port = free_port()
    graph.start_node('cell_view', 'live_view', namespace='/cell',
                     parameters=[{'port': port, 'discovery_period_s': 0.2}])
    # A latched history of two, as the hole records keep the last 100: a later client gets both.
    latched = probe.node.create_publisher(String, '/cell/test/latched', QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=3, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(String(data='set once'))
    latched.publish(String(data='set twice'))
    state = probe.node.create_publisher(CellState, '/cell/orchestrator/state', LATCHED_QOS)
    state.publish(CellState(state_name='IDLE', campaign_id='quiet'))
    url = f'ws://127.0.0.1:{port}'
    with FoxgloveClient(url, open_timeout_s=30.0) as first, FoxgloveClient(url) as later:
        for client in (first, later):  # the second subscribes once the first had its message
            client.channel('/cell/test/latched', timeout_s=20.0)
            client.subscribe(['/cell/test/latched', '/view/cell'])
            got: dict[str, list[Any]] = {'/cell/test/latched': [], '/view/cell': []}
            while len(got['/cell/test/latched']) < 2 or not got['/view/cell']:  # in whichever order they come
                received = client.next_message(timeout_s=10.0)
                got[received.topic].append(client.decode(received))
            assert [m.data for m in got['/cell/test/latched'][:2]] == ['set once', 'set twice']
            assert got['/view/cell'][0]['state'] == 'IDLE'


def test_a_client_that_stops_reading_holds_at_most_client_backlog_messages(
        graph: GraphHarness, probe: GraphProbe) -> None:
    # The SDK queues each client's messages; a full queue drops the oldest. Unbounded (its default
    # 1024), a stalled client of the campaign's images would hold 2.6 GB in the node.
    from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: PLC0415
    from std_msgs.msg import String  # noqa: PLC0415
    port, topic, sent, backlog = free_port(), '/cell/test/burst', 300, 16
    graph.start_node('cell_view', 'live_view', namespace='/cell',
                     parameters=[{'port': port, 'discovery_period_s': 0.2, 'client_backlog': backlog}])
    burst = probe.node.create_publisher(String, topic, QoSProfile(depth=sent, reliability=ReliabilityPolicy.RELIABLE))
    with FoxgloveClient(f'ws://127.0.0.1:{port}', open_timeout_s=30.0) as client:
        client.channel(topic, timeout_s=20.0)
        client.subscribe([topic])
        probe.wait_until(lambda: burst.get_subscription_count() > 0, 20.0, 'the live view did not subscribe')
        padding = 'x' * 200_000
        for index in range(sent):
            burst.publish(String(data=f'{index} {padding}'))
            time.sleep(0.002)
        time.sleep(3.0)  # the node forwards the burst while the client reads nothing
        received = []
        while True:
            try:
                received.append(int(client.decode(client.next_message(topic, timeout_s=3.0)).data.split()[0]))
            except ClientError:
                break
    # What the client gets: the queue's last messages and what the sockets held (56 here with a
    # backlog of 16; all 300 with the SDK's 1024), the newest among them.
    assert received and received[-1] == sent - 1
    assert len(received) < sent // 2, f'received {len(received)} of {sent} with a backlog of {backlog}'
