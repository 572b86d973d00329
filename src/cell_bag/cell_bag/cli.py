"""``cell bag``: rosbag2 bags with MCAP storage, from the command line.

    cell bag info BAG                        what `ros2 bag info` prints for a bag
    cell bag recover BAG                     rebuild a bag whose recorder died, chunk by chunk
    cell bag filter BAG OUT [-e RE] [-x RE]  copy the selected topics into a new bag
    cell bag record [TOPIC...] [-a] [-e RE] [-x RE] [-o BAG]   record live topics until Ctrl-C
    cell bag play BAG [--rate R] [--loop] [--clock [HZ]] ...     publish a bag into the graph

``record`` and ``play`` also take ``--ros-args ...`` (node name, namespace, parameters such as
``use_sim_time``), and the package has them as the executables ``bag_record`` and ``bag_play``, so
that a graph config can record or play like any other node::

    nodes:
      - {package: cell_bag, executable: bag_record, arguments: [-a, -o, /tmp/run/bag]}

The verbs only parse and call the library's modules, :mod:`cell_bag.recorder` and :mod:`cell_bag.player`.
Exit codes as ``cell``'s: 0 success; 2 a usage or config error; 3 no subscriber came in time.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from cell_bag.info import info_text
from cell_bag.reader import BagReader, filter_bag
from cell_bag.recover import recover
from cell_bag.selection import Selection, check_patterns
from cell_bag.writer import MAX_DURATION_S, BagWriter
from cell_common.errors import EXIT_NOT_READY, EXIT_OK, EXIT_USAGE, CellError, ConfigError


def _error(message: str) -> None:
    print(f'cell: error: {message}', file=sys.stderr, flush=True)


def cmd_bag_info(args: argparse.Namespace) -> int:
    print(info_text(args.bag), flush=True)
    return EXIT_OK


def cmd_bag_filter(args: argparse.Namespace) -> int:
    keep = Selection.named_or_all(regex=args.regex or '', exclude=args.exclude_regex or '').selects
    counts = filter_bag(args.bag, args.output, keep=keep, compression=args.compression)
    print(f'[cell bag filter] {sum(counts.values())} messages of {len(counts)} topics into {args.output}', flush=True)
    print(info_text(args.output), flush=True)
    return EXIT_OK


def cmd_bag_recover(args: argparse.Namespace) -> int:
    print(recover(args.bag).summary(), flush=True)
    print(info_text(args.bag), flush=True)
    return EXIT_OK


class _RosNode:
    """A node in its own context with our signal handling: SIGINT/SIGTERM set ``stop``."""

    def __init__(self, name: str, ros_args: Sequence[str], use_sim_time: bool | None = None) -> None:
        import rclpy  # noqa: PLC0415 (the other verbs need no ROS context)
        from rclpy.exceptions import NameValidationException, ParameterException  # noqa: PLC0415
        from rclpy.node import Node  # noqa: PLC0415
        from rclpy.parameter import Parameter  # noqa: PLC0415

        from cell_common.executors import single_threaded_executor  # noqa: PLC0415
        from cell_common.stop import stop_on_signals  # noqa: PLC0415

        self._signals = contextlib.ExitStack()  # the previous handlers come back at close()
        self.stop = self._signals.enter_context(stop_on_signals())
        self.context = rclpy.Context()
        # A flag given on the command line wins over the parameter files of --ros-args.
        overrides = [] if use_sim_time is None else [Parameter('use_sim_time', value=use_sim_time)]
        try:
            rclpy.init(args=['cell', '--ros-args', *ros_args] if ros_args else None, context=self.context,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
            self.node = Node(name, context=self.context, parameter_overrides=overrides)
        except (RuntimeError, ParameterException, NameValidationException) as error:
            # rclpy's errors, in one line: of a bad --node-name, of --ros-args if given, else the middleware's
            rclpy.try_shutdown(context=self.context)
            self._signals.close()
            blamed = ('--node-name' if isinstance(error, NameValidationException)
                      else '--ros-args' if ros_args else 'cannot start a ROS node')
            message = ' '.join(str(error).split())
            raise ConfigError(f'{blamed}: {type(error).__name__}: {message}') from error
        self.executor = single_threaded_executor(self.context)
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self._spin, daemon=True)

    def _spin(self) -> None:
        import rclpy  # noqa: PLC0415
        from rclpy.executors import ExternalShutdownException  # noqa: PLC0415
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except RuntimeError:
            if rclpy.ok(context=self.context):
                raise

    def close(self) -> None:
        import rclpy  # noqa: PLC0415
        self.executor.shutdown()
        if self.spinner.is_alive():
            self.spinner.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._signals.close()


def cmd_bag_record(args: argparse.Namespace) -> int:
    from cell_bag.recorder import Recorder  # noqa: PLC0415 (no ROS for the others)

    if not (args.topics or args.all or args.regex):
        raise ConfigError('name topics, or give --all or --regex')
    check_patterns(args.regex, args.exclude)
    if args.queue_depth < 1:
        raise ConfigError(f'--queue-depth must be >= 1, got {args.queue_depth}')
    if args.max_bag_size < 0:
        raise ConfigError(f'--max-bag-size must be >= 0 bytes (0: no split), got {args.max_bag_size}')
    if not 0 <= args.max_bag_duration <= MAX_DURATION_S:  # nan fails this too
        raise ConfigError(f'--max-bag-duration must be 0 (no split) to {MAX_DURATION_S:.0f} s, '
                          f'got {args.max_bag_duration}')
    output = args.output or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    if args.next_free_name:
        output = str(next_free_name(Path(output)))
    writer = BagWriter(output, compression=args.compression, max_bagfile_size=args.max_bag_size,
                           max_bagfile_duration_s=args.max_bag_duration)
    try:
        ros = _RosNode(args.node_name, args.ros_args, use_sim_time=True if args.use_sim_time else None)
    except BaseException:
        writer.discard()  # nothing recorded: an empty bag left there made the retry refuse its name
        raise
    use_sim_time = bool(ros.node.get_parameter('use_sim_time').value)
    recorder = Recorder(ros.node, writer, Selection(tuple(args.topics), args.regex, args.all, args.exclude,
                                                    args.include_hidden_topics),
                        use_sim_time=use_sim_time, queue_depth=args.queue_depth)
    print(f'[cell bag record] recording into {output}; Ctrl-C stops', flush=True)
    ros.spinner.start()  # messages are written from the executor's thread; topics are discovered here
    try:
        while True:
            for topic in recorder.discover():
                print(f'[cell bag record] subscribed to {topic}', flush=True)
            if ros.stop.wait(0.5):
                break
        recorder.drain()  # what the subscriptions hold when the stop came
    finally:
        ros.close()
        writer.close()
    print(recorder.report(), flush=True)
    print(f'[cell bag record] {sum(c.written for c in recorder.counts.values())} messages in {output}', flush=True)
    return EXIT_OK


def next_free_name(path: Path) -> Path:
    """``path`` if it is free, else the first free ``<path>_<k>`` (k = 2, 3, ...).

    >>> import tempfile; root = Path(tempfile.mkdtemp())
    >>> next_free_name(root / 'bag').name
    'bag'
    >>> (root / 'bag').mkdir(); (root / 'bag_2').mkdir(); next_free_name(root / 'bag').name
    'bag_3'
    """
    if not path.exists():
        return path
    k = 2
    while path.with_name(f'{path.name}_{k}').exists():
        k += 1
    return path.with_name(f'{path.name}_{k}')


def cmd_bag_play(args: argparse.Namespace) -> int:
    from cell_bag.player import PlaybackError, Player, PlayOptions  # noqa: PLC0415

    remap = {}
    for rule in args.remap:
        old, sep, new = rule.partition(':=')
        if not sep or not old or not new:
            raise ConfigError(f'--remap {rule!r}: expected old:=new')
        remap[old] = new
    options = PlayOptions(rate=args.rate, loop=args.loop, topics=tuple(args.topics), exclude=args.exclude_topics,
                          regex=args.regex, remap=remap, clock_hz=args.clock, start_offset_s=args.start_offset,
                          playback_duration_s=args.playback_duration, start_paused=args.start_paused,
                          wait_for_subscribers_s=args.wait_for_subscribers,
                          wait_for_all_acked_s=args.wait_for_all_acked / 1000.0)
    options.check()
    reader = BagReader(args.bag)
    ros = _RosNode(args.node_name, args.ros_args)
    try:
        player = Player(ros.node, reader, options)
        ros.spinner.start()  # the control services; the messages go out from this thread
        def stop_on_signal() -> None:
            ros.stop.wait()
            player.stop()

        threading.Thread(target=stop_on_signal, daemon=True).start()
        print(f'[cell bag play] playing {len(player.topics)} topics of {args.bag} at rate {args.rate}'
              + (' (paused: call ~/resume)' if args.start_paused else ''), flush=True)
        player.play()
    except PlaybackError as error:
        _error(str(error))
        return EXIT_NOT_READY
    finally:
        ros.close()
    late = sorted(player.errors_ns)
    if late:
        print(f'[cell bag play] {player.published} messages; lateness p50 {late[len(late) // 2] / 1e6:.3f} ms, '
              f'p99 {late[min(len(late) - 1, int(len(late) * 0.99))] / 1e6:.3f} ms', flush=True)
    else:
        print(f'[cell bag play] {player.published} messages', flush=True)
    return EXIT_OK


def _regex(text: str) -> str:
    try:
        re.compile(text)
    except re.error as error:
        raise argparse.ArgumentTypeError(f'not a regular expression: {text!r} ({error})') from None
    return text


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog='cell bag', description=__doc__.split('\n\n')[0])
    bags = top.add_subparsers(dest='bag_verb', required=True, metavar='BAG_VERB')
    info = bags.add_parser('info', help='what `ros2 bag info` prints: duration, start, end, size, topics')
    info.add_argument('bag', help='the bag directory')
    info.set_defaults(func=cmd_bag_info)
    convert = bags.add_parser('filter', help='copy the topics a regex selects into a new bag (as `ros2 bag convert` '
                                             'with a topic selection)')
    convert.add_argument('bag', help='the bag directory to read')
    convert.add_argument('output', help='the bag directory to write (must not exist)')
    convert.add_argument('-e', '--regex', type=_regex,
                         help='keep the topics whose whole name this regular expression matches')
    convert.add_argument('-x', '--exclude-regex', type=_regex, help='leave out the topics whose whole name it matches')
    convert.add_argument('--compression', choices=('none', 'zstd'), default='none',
                         help='MCAP chunk compression of the new bag (default none)')
    convert.set_defaults(func=cmd_bag_filter)
    recover = bags.add_parser('recover', help='rebuild a bag whose recorder died: every message of every complete '
                                              'chunk, and a metadata.yaml (the originals are kept as *.orig)')
    recover.add_argument('bag', help='the bag directory')
    recover.set_defaults(func=cmd_bag_recover)
    record = bags.add_parser('record', help='record live topics raw until Ctrl-C or SIGTERM, counting losses')
    record.add_argument('topics', nargs='*', help='topic names to record')
    record.add_argument('-a', '--all', action='store_true', help='record every topic')
    record.add_argument('-e', '--regex', default='', help='record the topics whose whole name this regular '
                        'expression matches (as rosbag2: "/cell/.*")')
    record.add_argument('-x', '--exclude', default='', help='leave out the topics whose whole name it matches')
    record.add_argument('--include-hidden-topics', action='store_true',
                        help='record hidden topics too (a name part starting with "_", such as _action/status)')
    record.add_argument('-o', '--output', help='the bag directory to create (default: rosbag2_<date>-<time>)')
    record.add_argument('--next-free-name', action='store_true',
                        help='if the output exists (a recorder restarted after a crash), record into the first free '
                             'OUTPUT_<k>, k = 2, 3, ... (not in rosbag2)')
    record.add_argument('--use-sim-time', action='store_true', help="log times from the graph's /clock")
    record.add_argument('--compression', choices=('none', 'zstd'), default='none', help='MCAP chunk compression')
    record.add_argument('--max-bag-size', type=int, default=0, metavar='BYTES', help='split at this file size')
    record.add_argument('--max-bag-duration', type=float, default=0.0, metavar='S', help='split after this long')
    record.add_argument('--queue-depth', type=int, default=1000, help='subscription depth per topic')
    record.add_argument('--node-name', default='cell_bag_recorder', help='the recorder node\'s name')
    record.set_defaults(func=cmd_bag_record)
    play = bags.add_parser('play', help="publish a bag's messages raw with their recorded timing")
    play.add_argument('bag', help='the bag directory')
    play.add_argument('-r', '--rate', type=float, default=1.0, help='playback rate (default 1)')
    play.add_argument('-l', '--loop', action='store_true', help='play again and again until Ctrl-C')
    play.add_argument('--topics', nargs='+', default=[], help='play only these topics')
    play.add_argument('-e', '--regex', default='', help='play only the topics whose whole name this expression '
                      'matches')
    play.add_argument('-x', '--exclude-topics', default='', help='leave out the topics whose whole name it matches')
    play.add_argument('--remap', nargs='+', default=[], metavar='OLD:=NEW', help='publish OLD as NEW')
    play.add_argument('--clock', type=float, nargs='?', const=40.0, default=0.0, metavar='HZ',
                      help='publish /clock from the bag time (default 40 Hz when given without a value)')
    play.add_argument('--start-offset', type=float, default=0.0, metavar='S', help='start this far into the bag')
    play.add_argument('--playback-duration', type=float, default=0.0, metavar='S',
                      help='play only this long (default 0: to the end)')
    play.add_argument('--start-paused', action='store_true', help='wait for ~/resume before playing')
    play.add_argument('--wait-for-subscribers', type=float, nargs='?', const=60.0, default=0.0, metavar='S',
                      help='start once every played topic (and /clock) has a matched subscriber, waiting at '
                           'most S seconds (default 60 when given without a value)')
    play.add_argument('--wait-for-all-acked', type=float, default=5000.0, metavar='MS',
                      help="as rosbag2's: after the last message, wait at most MS milliseconds for every reliable "
                           "subscriber to acknowledge every message (0: as long as it takes; default 5000)")
    play.add_argument('--node-name', default='cell_bag_player', help="the player node's name")
    play.set_defaults(func=cmd_bag_play)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """``cell bag VERB ...``: argv starts with the verb (info, recover, filter, record, play)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if '--ros-args' in argv:  # the node's own arguments, for record and play
        at = argv.index('--ros-args')
        argv, ros_args = argv[:at], argv[at + 1:]
    args = parser().parse_args(argv)
    args.ros_args = ros_args
    try:
        return int(args.func(args))
    except CellError as error:
        _error(str(error))
        return EXIT_USAGE


def bag_record_main() -> int:
    """The ``bag_record`` executable: ``cell bag record`` as a node of a graph config."""
    return main(['record', *sys.argv[1:]])


def bag_play_main() -> int:
    """The ``bag_play`` executable: ``cell bag play`` as a node of a graph config."""
    return main(['play', *sys.argv[1:]])


if __name__ == '__main__':
    sys.exit(main())
