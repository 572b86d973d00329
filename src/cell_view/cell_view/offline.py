"""``cell view BAG``: the live view's derived channels for a recorded campaign, as an MCAP file.

The bag has the graph's topics (the camera's images, the records) but not ``/view/scene``,
``/view/tf``, ``/view/cuts`` and ``/view/cell``, which the live view computes. This replays the
bag's orchestrator state, hole records and robot poses through the same code (cell_view.channels)
into ``view.mcap`` (default: beside the bag), written by foxglove-sdk's MCAP writer with the bag's
log times. Open the bag's MCAP file and view.mcap together in Foxglove with layouts/cell.json.

    cell view runs/<id>/bag [-o FILE] [--namespace /cell] [--scenario FILE]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import foxglove
from cell_msgs.msg import CellState, HoleRecord
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import deserialize_message

from cell_bag.errors import BagError
from cell_bag.reader import BagReader
from cell_sim.scenario import ScenarioError, load_scenario
from cell_view.channels import ViewChannels

VIEW_FILE = 'view.mcap'


def write_view(bag: Path, output: Path, *, namespace: str = '/cell', scenario_file: str = '') -> dict[str, int]:
    """Write ``output`` from ``bag``; the messages read per topic. A run that fails leaves no ``output``."""
    if output.exists():
        raise BagError(f'{output} exists: it is never overwritten')
    reader = BagReader(bag)
    topics = {f'{namespace}/orchestrator/state': CellState, f'{namespace}/orchestrator/hole_records': HoleRecord,
              f'{namespace}/master_robot/tcp_pose': PoseStamped, f'{namespace}/slave_robot/tcp_pose': PoseStamped}
    present = {name: kind for name, kind in topics.items() if name in reader.topics}
    if f'{namespace}/orchestrator/hole_records' not in present:
        raise BagError(f'{bag} has no {namespace}/orchestrator/hole_records: not a campaign bag of that namespace')
    context = foxglove.Context()
    view = ViewChannels(context, load_scenario(scenario_file or None).layout)
    counts = dict.fromkeys(present, 0)
    try:
        writer = foxglove.open_mcap(output, context=context)  # a new file only: the unlink below is of ours
    except OSError as error:
        raise BagError(f'{output}: cannot create it ({error})') from error
    try:
        with writer:
            for message in reader.messages(set(present)):
                decoded = deserialize_message(message.data, present[message.topic])
                counts[message.topic] += 1
                if message.topic.endswith('/state'):
                    view.on_state(decoded, message.log_time_ns)
                elif message.topic.endswith('/hole_records'):
                    view.on_record(decoded, message.log_time_ns)
                else:
                    position = decoded.pose.position
                    view.on_pose(message.topic.endswith('master_robot/tcp_pose'),
                                 (position.x, position.y, position.z), message.log_time_ns)
    except BaseException:
        output.unlink(missing_ok=True)  # ours, half-written: left there, it made the retry refuse to overwrite
        raise
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='cell view', description=__doc__.split('\n', 1)[0])
    parser.add_argument('bag', help='a campaign bag (rosbag2 directory)')
    parser.add_argument('-o', '--output', help=f'the MCAP file to write (default: {VIEW_FILE} beside the bag)')
    parser.add_argument('--namespace', default='/cell', help='the cell\'s namespace in the bag (default /cell)')
    parser.add_argument('--scenario', default='', help='the scenario YAML the campaign ran (its panel layout)')
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    output = Path(args.output) if args.output else bag.parent / VIEW_FILE
    try:
        counts = write_view(bag, output, namespace=args.namespace.rstrip('/') or '/', scenario_file=args.scenario)
    except (BagError, ScenarioError) as error:
        print(f'cell: error: {error}', file=sys.stderr, flush=True)
        return 2
    print(f'[cell view] {output}: ' + ', '.join(f'{n} {t.rsplit("/", 2)[-2]}/{t.rsplit("/", 1)[-1]}'
                                               for t, n in counts.items()), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
