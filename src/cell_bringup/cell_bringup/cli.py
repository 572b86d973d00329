"""The ``cell`` command: run nodes and graphs of the countersinking cell.

    cell node PACKAGE EXECUTABLE [ARGS...]   run one node, as `ros2 run` does
    cell launch CONFIG [--check]             run a graph config until Ctrl-C
    cell run [--panels N] [--seed S] ...      the main job: a whole campaign, recorded, with its report
    cell report RUN_DIR [--studies]          rewrite a run's report from its holes.csv (and study its bag)
    cell redecide BAG [--theta T] [--sweep]   the procedure offline on a recorded campaign, other parameters
    cell bag info BAG                        what `ros2 bag info` prints for a bag
    cell bag recover BAG                     rebuild a bag whose recorder died, chunk by chunk
    cell bag filter BAG OUT [-e RE] [-x RE]  copy the selected topics into a new bag
    cell bag record [TOPIC...] [-a] [-e RE] [-x RE] [-o BAG]   record live topics until Ctrl-C
    cell bag play BAG [--rate R] [--loop] [--clock [HZ]] ...     publish a bag into the graph

The ``bag`` verbs are cell_bag's (:mod:`cell_bag.cli`), which also has ``bag record`` and ``bag play``
as the executables ``bag_record`` and ``bag_play`` of a graph config.

Exit codes: 0 success; 1 a node failed (a required node exited, a node did
not stop cleanly); 2 a usage or config error; 3 nodes did not come up in time.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from cell_bringup.ament import find_executable, package_executables
from cell_bringup.config import GraphConfig, load_config
from cell_bringup.errors import CellError, ConfigError, NodeNotReadyError, RequiredNodeExitedError
from cell_bringup.graph import GraphProbe
from cell_bringup.launcher import Launcher
from cell_bringup.process import child_environment
from cell_common.errors import EXIT_NODE_FAILED, EXIT_NOT_READY, EXIT_OK, EXIT_USAGE
from orchestrator.procedure import PAPER, PROTOCOLS

DEFAULT_CONFIG = 'package://cell_bringup/config/cell.yaml'


def _error(message: str) -> None:
    print(f'cell: error: {message}', file=sys.stderr, flush=True)


def cmd_node(args: argparse.Namespace) -> int:
    """Replace this process with the node's executable (same pid, signals go straight to it)."""
    if args.list:
        print('\n'.join(package_executables(args.package)))
        return EXIT_OK
    if not args.executable:
        raise ConfigError('cell node: an EXECUTABLE is required (or --list)')
    path = find_executable(args.package, args.executable)
    os.execve(path, [str(path), *args.arguments], child_environment())  # noqa: S606 - as ros2 run
    return EXIT_NODE_FAILED  # not reached


def _infrastructure_service(name: str) -> bool:
    """Services every rclpy node or action server offers, not the node's own."""
    leaf = name.rsplit('/', 1)[-1]
    return '/_action/' in name or 'parameter' in leaf or leaf == 'get_type_description'


def _print_interfaces(probe: GraphProbe, launcher: Launcher) -> None:
    print(f'{"node":32} {"pid":>7} {"pub":>4} {"sub":>4} {"srv":>4} {"act":>4}', flush=True)
    for process in launcher.processes:
        if not process.spec.ready:
            print(f'{process.name:32} {process.pid:>7}  (not a ROS node)')
            continue
        found = probe.node_interfaces(process.name)
        services = [s for s in found.services if not _infrastructure_service(s)]
        print(f'{process.name:32} {process.pid:>7} {len(found.publishers):>4} '
              f'{len(found.subscriptions):>4} {len(services):>4} {len(found.action_servers):>4}',
              flush=True)


def launch(config: GraphConfig, *, check: bool, ready_timeout_s: float | None) -> int:
    """Run a graph; with ``check``, bring it up, show every node, and shut it down."""
    stop = threading.Event()
    previous = {signum: signal.signal(signum, lambda *_: stop.set())
                for signum in (signal.SIGINT, signal.SIGTERM)}
    launcher = Launcher(config)
    code = EXIT_OK
    probe = GraphProbe(name='cell_launch')
    try:
        launcher.start()
        seconds = launcher.wait_ready(probe, ready_timeout_s, stop=stop)
        if stop.is_set():
            print('[cell launch] interrupted before every node was up', flush=True)
        else:
            print(f'[cell launch] all {len(config.nodes)} nodes are up ({seconds:.1f} s)', flush=True)
            if check:
                _print_interfaces(probe, launcher)
            else:
                launcher.run(stop)
    except NodeNotReadyError as error:
        _error(str(error))
        code = EXIT_NOT_READY
    except RequiredNodeExitedError as error:
        _error(str(error))
        code = EXIT_NODE_FAILED
    finally:
        results = launcher.shutdown()
        probe.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    unclean = [r for r in results if not r.clean]
    if unclean and code == EXIT_OK:
        _error('node(s) did not stop cleanly: ' + ', '.join(
            f'{r.name} (exit code {r.returncode}{", needed SIGKILL" if r.signal == "SIGKILL" else ""})'
            for r in unclean))
        code = EXIT_NODE_FAILED
    if code == EXIT_OK:
        print(f'[cell launch] all {len(results)} nodes stopped cleanly', flush=True)
    return code


def cmd_launch(args: argparse.Namespace) -> int:
    return launch(load_config(args.config), check=args.check, ready_timeout_s=args.ready_timeout)


def cmd_run(args: argparse.Namespace) -> int:
    from cell_bringup.campaign import CampaignOptions, run_campaign  # noqa: PLC0415 (pulls in matplotlib)

    options = CampaignOptions(
        panels=args.panels, first_panel=args.first_panel, holes_per_panel=args.holes, seed=args.seed,
        scenario_file=args.scenario or '',
        theta1_mm=args.theta1, theta2_mm=args.theta2, initial_dataset_size=args.initial_dataset_size,
        real_time_factor=args.rtf, protocol=args.protocol, bag_images=not args.no_images,
        bag_raw_signals=not args.no_raw_signals, campaign_id=args.campaign_id or '', output=args.output or '',
        config=args.config, timeout_s=args.timeout)
    return run_campaign(options)


def cmd_report(args: argparse.Namespace) -> int:
    from cell_bringup.report import report_main  # noqa: PLC0415

    return report_main([str(args.run_dir), *(['--studies'] if args.studies else [])])


def cmd_bag(args: argparse.Namespace) -> int:
    from cell_bag.cli import main as bag_main  # noqa: PLC0415 (rclpy and mcap only for this verb)
    return bag_main(args.arguments)


def cmd_redecide(args: argparse.Namespace) -> int:
    from cell_bringup.redecide import redecide_main  # noqa: PLC0415 (torch only for this verb)
    return redecide_main(args.arguments)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f'expected a positive number of seconds, got {text!r}')
    return value


def _add_run(verbs: Any) -> None:
    run = verbs.add_parser('run', help='the main job: a whole campaign on the simulated cell, recorded, with its '
                                       'report (runs/<campaign>/)')
    run.add_argument('--panels', type=int, default=7, help='panels of 44 holes (default 7, as the paper)')
    run.add_argument('--first-panel', type=int, default=1, help='first panel (default 1)')
    run.add_argument('--holes', type=int, default=44, help='holes per panel, the first ones (default all 44)')
    run.add_argument('--seed', type=int, default=PAPER.seed, help='seed of the perturbations and the simulated process')
    run.add_argument('--scenario', help='scenario YAML merged over the default one (cell_sim)')
    run.add_argument('--theta1', type=float, default=PAPER.theta1_mm,
                     help='uncertainty threshold of Model 1, mm (default %(default)s, the paper\'s)')
    run.add_argument('--theta2', type=float, default=PAPER.theta2_mm,
                     help='uncertainty threshold of Model 2, mm (default %(default)s, the paper\'s)')
    run.add_argument('--initial-dataset-size', type=int, default=PAPER.initial_dataset_size,
                     help='cuts per model before predicting (default %(default)s, the paper\'s)')
    run.add_argument('--rtf', type=float, default=40.0, help='real-time factor of the simulated clock (default 40)')
    run.add_argument('--protocol', choices=PROTOCOLS, default=PAPER.protocol,
                     help='paper (default): every cut measured, the measured E1 corrects cut 2, the models learn '
                          'only the labels they request; closed-loop: the predicted E1 corrects cut 2 when the '
                          'model did not ask, every cut still measured for scoring; production: no measurement '
                          'beyond those requested')
    run.add_argument('--no-images', action='store_true', help='leave the camera images out of the bag')
    run.add_argument('--no-raw-signals', action='store_true', help="leave the DAQ's sample blocks out of the bag")
    run.add_argument('--campaign-id', help='campaign id (default: c<date>_<time>)')
    run.add_argument('-o', '--output', help='run folder to create (default: runs/<campaign id>)')
    run.add_argument('--config', default=DEFAULT_CONFIG, help='graph config (default: %(default)s)')
    run.add_argument('--timeout', type=_positive, default=7200.0, metavar='S',
                     help='abort the campaign after this long (wall time, default 7200 s)')
    run.set_defaults(func=cmd_run)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog='cell', description=__doc__.split('\n\n')[0])
    verbs = top.add_subparsers(dest='verb', required=True, metavar='VERB')

    node = verbs.add_parser('node', help='run one node of a package, as `ros2 run` does')
    node.add_argument('package')
    node.add_argument('executable', nargs='?')
    node.add_argument('arguments', nargs=argparse.REMAINDER,
                      help='passed to the node, e.g. --ros-args -p name:=value')
    node.add_argument('--list', action='store_true', help="list the package's executables")
    node.set_defaults(func=cmd_node)

    launch = verbs.add_parser('launch', help='run a graph config until Ctrl-C or SIGTERM')
    launch.add_argument('config', help='graph config: a path or package://<pkg>/<path>')
    launch.add_argument('--check', action='store_true', help='bring the graph up, show every node, then shut it down')
    launch.add_argument('--ready-timeout', type=_positive, metavar='S',
                        help="seconds for every node to appear (default: the config's ready_timeout_s)")
    launch.set_defaults(func=cmd_launch)

    _add_run(verbs)

    report = verbs.add_parser('report', help="rewrite a run's figures, report.html and summary.json from its "
                                             'holes.csv')
    report.add_argument('run_dir', help='the run folder')
    report.add_argument('--studies', action='store_true',
                        help="also replay the run's bag under other parameters (cell redecide --sweep) and add the "
                        'trade-off to the report')
    report.set_defaults(func=cmd_report)

    redecide = verbs.add_parser('redecide', add_help=False,
                                help='the procedure offline on a recorded campaign whose every cut was measured, '
                                'with other parameters (cell redecide --help)')
    redecide.add_argument('arguments', nargs=argparse.REMAINDER)
    redecide.set_defaults(func=cmd_redecide)

    bags = verbs.add_parser('bag', add_help=False, help='rosbag2 bags, MCAP storage: info, recover, filter, '
                                                        'record, play (cell bag --help)')
    bags.add_argument('arguments', nargs=argparse.REMAINDER)
    bags.set_defaults(func=cmd_bag)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CellError as error:
        _error(str(error))
        return EXIT_USAGE


if __name__ == '__main__':
    sys.exit(main())
