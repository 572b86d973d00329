"""`cell bag record` and `cell bag play` on a live graph: every message, raw and in order, its QoS, nothing
lost, a bag that rosbags decodes, recording from a graph config, /clock from a played bag, and the
player's rosbag2 control services."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from cell_msgs.action import Inspect
from cell_msgs.msg import CutFeatures
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from rosbag2_interfaces.srv import GetRate, IsPaused, Resume, SetRate, TogglePaused
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from cell_bag.layout import TopicInfo
from cell_bag.reader import BagReader
from cell_bag.writer import BagWriter
from cell_bringup.ament import find_executable
from cell_bringup.graph import GraphProbe
from cell_bringup.process import child_environment
from cell_bringup.testing import CellCommand as Command
from cell_bringup.testing import GraphHarness

CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


@pytest.fixture
def recorder_output(tmp_path: Path) -> Path:
    return tmp_path / 'recorded'


@contextlib.contextmanager
def recording(*arguments: str) -> Iterator[subprocess.Popen[str]]:
    """`cell bag record ARGUMENTS` for the block (ended with :func:`stop`; killed if it is still running)."""
    process = subprocess.Popen([str(find_executable('cell_campaign', 'cell')), 'bag', 'record', *arguments],
                               env=child_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


def stop(process: subprocess.Popen[str]) -> tuple[str, str]:
    """SIGINT, as Ctrl-C: the recorder closes its bag and prints its report."""
    process.send_signal(signal.SIGINT)
    return process.communicate(timeout=30.0)


def test_record_writes_every_message_raw_and_in_order(probe: GraphProbe, recorder_output: Path) -> None:
    namespace = f'/rec_{int(time.monotonic() * 1000) % 100000}'
    chatter = probe.node.create_publisher(String, f'{namespace}/chatter', QoSProfile(depth=50))
    features = probe.node.create_publisher(CutFeatures, f'{namespace}/features', qos_profile_sensor_data)
    ignored = probe.node.create_publisher(String, f'{namespace}/features_ignored', 10)
    try:
        with recording('-e', f'{namespace}/.*', '-x', '.*features_ignored', '-o', str(recorder_output)) as process:
            probe.wait_until(lambda: chatter.get_subscription_count() > 0 and features.get_subscription_count() > 0,
                             30.0, 'the recorder subscribed to both topics')
            time.sleep(1.0)  # matched on our side first: let the recorder's side match too
            sent = []
            for i in range(300):
                message = String(data=f'message {i}')
                chatter.publish(message)
                ignored.publish(message)
                sent.append(message)
                if i % 6 == 0:
                    features.publish(CutFeatures(record_id=f'r{i}', values=[float(i)], names=['x']))
                time.sleep(0.002)
            time.sleep(1.0)
            out, err = stop(process)
    finally:
        probe.node.destroy_publisher(chatter)
        probe.node.destroy_publisher(features)
        probe.node.destroy_publisher(ignored)
    assert process.returncode == 0, out + err
    assert f'{namespace}/chatter' in out and 'not counted' not in out
    report = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith(namespace)}
    assert report[f'{namespace}/chatter'] == ['300', '0'], out  # written, lost

    reader = BagReader(recorder_output)
    recorded = [m.data for m in reader.messages({f'{namespace}/chatter'})]
    # The CDR of the wire (DDS pads it to 4 bytes, as rosbag2 records it), the same messages in order.
    assert [deserialize_message(data, String) for data in recorded] == sent
    assert all(data.startswith(serialize_message(message)) for data, message in zip(recorded, sent, strict=True))
    assert reader.topics[f'{namespace}/chatter'].offered_qos_profiles[0]['reliability'] == 'reliable'
    assert reader.topics[f'{namespace}/features'].offered_qos_profiles[0]['reliability'] == 'best_effort'
    times = [m.log_time_ns for m in reader.messages()]
    assert times == sorted(times)
    assert all(m.publish_time_ns <= m.log_time_ns for m in reader.messages())
    with AnyReader([recorder_output]) as any_reader:
        decoded = [any_reader.deserialize(raw, c.msgtype) for c, _, raw in any_reader.messages()
                   if c.topic.endswith('features')]
    assert len(decoded) == 50 and decoded[1].record_id == 'r6' and list(decoded[1].values) == [6.0]
    assert f'{namespace}/features_ignored' not in reader.topics  # excluded



def test_a_publisher_the_recording_cannot_receive_is_a_problem_in_the_report(
        probe: GraphProbe, recorder_output: Path) -> None:
    namespace = f'/incompatible_{int(time.monotonic() * 1000) % 100000}'
    reliable = probe.node.create_publisher(String, f'{namespace}/chatter', QoSProfile(depth=10))
    late = None
    try:
        with recording('-e', f'{namespace}/.*', '-o', str(recorder_output)) as process:
            probe.wait_until(lambda: reliable.get_subscription_count() > 0, 30.0, 'the recorder subscribed')
            # The recording asked for reliable delivery, as offered; a best-effort publisher cannot give it.
            late = probe.node.create_publisher(String, f'{namespace}/chatter',
                                               QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
            time.sleep(2.0)
            out, err = stop(process)
    finally:
        probe.node.destroy_publisher(reliable)
        if late is not None:
            probe.node.destroy_publisher(late)
    assert process.returncode == 0, out + err
    assert (f'problem: {namespace}/chatter: a publisher offers QoS the recording cannot receive (RELIABILITY)'
            in out), out + err


def test_hidden_topics_only_on_request_and_action_feedback_decodes(probe: GraphProbe, tmp_path: Path) -> None:
    namespace = f'/hid_{int(time.monotonic() * 1000) % 100000}'
    plain = probe.node.create_publisher(String, f'{namespace}/plain', QoSProfile(depth=50))
    feedback_topic = f'{namespace}/inspect/_action/feedback'  # what an action server publishes feedback on
    feedback = probe.node.create_publisher(Inspect.Impl.FeedbackMessage, feedback_topic, QoSProfile(depth=50))
    commands = [Command('bag', 'record', '-e', f'{namespace}/.*', '-o', str(tmp_path / 'plain')),
                Command('bag', 'record', '-e', f'{namespace}/.*', '--include-hidden-topics',
                        '-o', str(tmp_path / 'hidden'))]
    try:
        probe.wait_until(lambda: plain.get_subscription_count() == 2 and feedback.get_subscription_count() == 1,
                         30.0, 'both recorders on the plain topic, one on the hidden one')
        time.sleep(1.0)
        for i in range(10):
            plain.publish(String(data=str(i)))
            message = Inspect.Impl.FeedbackMessage()
            message.goal_id.uuid = list(range(i, i + 16))
            message.feedback.phase = f'phase {i}'
            feedback.publish(message)
            time.sleep(0.01)
        time.sleep(0.5)
        # SIGINT ends one, SIGTERM the other: both close their bag.
        outputs = [commands[0].interrupt(), commands[1].interrupt(signum=signal.SIGTERM)]
    finally:
        for command in commands:
            command.close()
        probe.node.destroy_publisher(plain)
        probe.node.destroy_publisher(feedback)
    assert all(code == 0 for code, _ in outputs), outputs
    assert all(f'messages in {tmp_path}' in output for _, output in outputs), outputs
    assert 'hidden topics' in outputs[0][1] and '--include-hidden-topics' in outputs[0][1]
    assert list(BagReader(tmp_path / 'plain').topics) == [f'{namespace}/plain']
    hidden = BagReader(tmp_path / 'hidden')
    assert hidden.topics[feedback_topic].type == 'cell_msgs/action/Inspect_FeedbackMessage'
    assert hidden.topics[feedback_topic].type_description_hash.startswith('RIHS01_')
    with AnyReader([tmp_path / 'hidden']) as reader:  # the definition comes from the bag's own schema
        decoded = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages() if c.topic == feedback_topic]
    assert [m.feedback.phase for m in decoded] == [f'phase {i}' for i in range(10)]
    assert list(decoded[3].goal_id.uuid) == list(range(3, 19))

def test_record_play_record_gives_the_same_bytes_order_and_timing(probe: GraphProbe, tmp_path: Path) -> None:
    namespace = f'/rt_{int(time.monotonic() * 1000) % 100000}'
    chatter = probe.node.create_publisher(String, f'{namespace}/a/chatter', QoSProfile(depth=50))
    commands: list[Command] = []
    try:
        first = Command('bag', 'record', '-e', f'{namespace}/a/.*', '-o', str(tmp_path / 'first'))
        commands.append(first)
        probe.wait_until(lambda: chatter.get_subscription_count() > 0, 30.0, 'the first recorder subscribed')
        time.sleep(1.0)
        for i in range(100):
            chatter.publish(String(data=f'message {i} ' + 'x' * (i % 7)))  # lengths that need CDR padding
            time.sleep(0.01)
        time.sleep(0.5)
        code, output = first.interrupt()
        assert code == 0, output

        again = Command('bag', 'record', '-e', f'{namespace}/b/.*', '-o', str(tmp_path / 'again'))
        commands.append(again)
        player = Command('bag', 'play', str(tmp_path / 'first'),
                         '--remap', f'{namespace}/a/chatter:={namespace}/b/chatter',
                         '--start-paused', '--node-name', f'player_{namespace[1:]}')
        commands.append(player)
        probe.wait_until(lambda: probe.node.count_subscribers(f'{namespace}/b/chatter') > 0
                         and probe.node.count_publishers(f'{namespace}/b/chatter') > 0, 30.0,
                         'the player and the second recorder are on the remapped topic')
        time.sleep(1.0)
        probe.call(Resume, f'/player_{namespace[1:]}/resume', Resume.Request(), timeout_s=10.0)
        code, output = player.process.wait(timeout=30.0), player.interrupt()[1]
        assert code == 0 and '100 messages' in output, output
        time.sleep(0.5)
        code, output = again.interrupt()
        assert code == 0, output
    finally:
        for command in commands:
            command.close()
        probe.node.destroy_publisher(chatter)
    original = list(BagReader(tmp_path / 'first').messages())
    replayed = list(BagReader(tmp_path / 'again').messages())
    assert len(original) == len(replayed) == 100
    assert [m.data for m in replayed] == [m.data for m in original]  # the same bytes, in order
    drift = max(abs((r.log_time_ns - replayed[0].log_time_ns) - (o.log_time_ns - original[0].log_time_ns))
                for o, r in zip(original, replayed, strict=True))
    assert drift < 20e6, drift  # within 20 ms over a second of playback, through two processes


def test_a_graph_config_records_on_the_graphs_simulated_time(
        graph: GraphHarness, probe: GraphProbe, tmp_path: Path) -> None:
    namespace = f'/cfg_{int(time.monotonic() * 1000) % 100000}'
    output = tmp_path / 'bag'
    config = tmp_path / 'graph.yaml'
    config.write_text(textwrap.dedent(f'''
        namespace: {namespace}
        parameters: [{{use_sim_time: true}}]
        nodes:
          - {{package: cell_sim, executable: sim_clock, parameters: [{{use_sim_time: false, start_time_s: 500.0}}]}}
          - {{package: cell_bag, executable: bag_record, name: recorder,
             arguments: [-e, '{namespace}/chatter', -o, {output}]}}
    '''))
    chatter = probe.node.create_publisher(String, f'{namespace}/chatter', QoSProfile(depth=50))
    try:
        launcher = graph.launch(config)  # ready: the recorder node is in the graph under its config name
        probe.wait_until(lambda: chatter.get_subscription_count() > 0, 30.0, 'the recorder subscribed')
        time.sleep(1.0)
        for i in range(50):
            chatter.publish(String(data=f'message {i}'))
            time.sleep(0.01)
        time.sleep(0.5)
        results = {r.name: r for r in launcher.shutdown()}
    finally:
        probe.node.destroy_publisher(chatter)
    assert results[f'{namespace}/recorder'].clean, results
    recorder_output = ''.join(p.output() for p in launcher.processes if p.name.endswith('recorder'))
    assert f'{namespace}/chatter' in recorder_output
    messages = list(BagReader(output).messages())
    assert [deserialize_message(m.data, String).data for m in messages] == [f'message {i}' for i in range(50)]
    # use_sim_time came from the config's parameters: log times are the sim clock's (from 500 s), not wall time.
    assert all(500e9 <= m.log_time_ns < 5000e9 for m in messages), messages[0].log_time_ns


def test_play_publishes_clock_from_the_bag_time(probe: GraphProbe, tmp_path: Path) -> None:
    namespace = f'/clk_{int(time.monotonic() * 1000) % 100000}'
    start_ns = 7_000_000_000_000  # 7000 s: far from any sim_clock of this test session
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic(TopicInfo(f'{namespace}/chatter', 'std_msgs/msg/String', []))
        for i in range(20):
            writer.write(f'{namespace}/chatter', serialize_message(String(data=str(i))), start_ns + i * 100_000_000)
    seen: list[int] = []
    subscription = probe.node.create_subscription(
        Clock, '/clock', lambda m: seen.append(m.clock.sec * 10**9 + m.clock.nanosec), CLOCK_QOS)
    player = Command('bag', 'play', str(tmp_path / 'bag'), '--clock', '50', '--start-paused',
                     '--node-name', f'player_{namespace[1:]}')
    try:
        probe.wait_for_service(f'/player_{namespace[1:]}/resume', 30.0)
        probe.wait_until(lambda: probe.node.count_publishers('/clock') > 0, 30.0, 'the player offers /clock')
        time.sleep(1.0)
        probe.call(Resume, f'/player_{namespace[1:]}/resume', Resume.Request(), timeout_s=10.0)
        assert player.process.wait(timeout=30.0) == 0, player.interrupt()[1]
    finally:
        player.close()
        probe.node.destroy_subscription(subscription)
    from_bag = [t for t in seen if start_ns <= t <= start_ns + 2_000_000_000]
    # 1.9 s of bag time at 50 Hz: about 95 ticks; best effort may lose a few, and order is kept.
    assert len(from_bag) >= 60, (len(from_bag), seen[:5])
    assert from_bag == sorted(from_bag)
    assert from_bag[-1] - from_bag[0] >= 1_500_000_000


def test_the_player_is_controlled_by_rosbag2s_services(probe: GraphProbe, tmp_path: Path) -> None:
    namespace = f'/ctl_{int(time.monotonic() * 1000) % 100000}'
    with BagWriter(tmp_path / 'bag') as writer:  # 2 s of bag time: 21 messages 100 ms apart
        writer.add_topic(TopicInfo(f'{namespace}/chatter', 'std_msgs/msg/String', []))
        for i in range(21):
            writer.write(f'{namespace}/chatter', serialize_message(String(data=str(i))), 10**18 + i * 100_000_000)
    arrivals: list[float] = []
    subscription = probe.node.create_subscription(
        String, f'{namespace}/chatter', lambda _: arrivals.append(time.monotonic()), QoSProfile(depth=50))
    node = f'/player_{namespace[1:]}'
    player = Command('bag', 'play', str(tmp_path / 'bag'), '--start-paused', '--node-name', node[1:])
    try:
        probe.wait_for_service(f'{node}/set_rate', 30.0)
        probe.wait_until(lambda: probe.node.count_publishers(f'{namespace}/chatter') > 0, 30.0, 'the player publishes')
        time.sleep(1.0)
        assert probe.call(IsPaused, f'{node}/is_paused', IsPaused.Request(), timeout_s=10.0).paused
        assert probe.call(GetRate, f'{node}/get_rate', GetRate.Request(), timeout_s=10.0).rate == 1.0
        assert not probe.call(SetRate, f'{node}/set_rate', SetRate.Request(rate=0.0), timeout_s=10.0).success
        assert probe.call(SetRate, f'{node}/set_rate', SetRate.Request(rate=4.0), timeout_s=10.0).success
        assert probe.call(GetRate, f'{node}/get_rate', GetRate.Request(), timeout_s=10.0).rate == 4.0
        time.sleep(0.5)
        assert not arrivals  # still paused: a rate change does not start playback
        probe.call(TogglePaused, f'{node}/toggle_paused', TogglePaused.Request(), timeout_s=10.0)
        assert player.process.wait(timeout=30.0) == 0, player.interrupt()[1]
        time.sleep(0.3)
    finally:
        player.close()
        probe.node.destroy_subscription(subscription)
    assert len(arrivals) == 21
    # 2 s of bag time at rate 4: 0.5 s of wall time (at rate 1 it would be 2 s).
    assert 0.4 < arrivals[-1] - arrivals[0] < 1.0, arrivals[-1] - arrivals[0]
