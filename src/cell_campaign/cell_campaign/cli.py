"""The ``cell`` command: run nodes, graphs and campaigns of the countersinking cell.

    cell node PACKAGE EXECUTABLE [ARGS...]   run one node, as `ros2 run` does
    cell launch CONFIG [--check]             run a graph config until Ctrl-C
    cell run [--panels N] [--seed S] ...      the main job: a whole campaign, recorded, with its report
    cell report RUN_DIR [--studies]          rewrite a run's report from its holes.csv (and study its bag)
    cell redecide BAG [--theta T] [--sweep]   the procedure offline on a recorded campaign, other parameters
    cell view BAG [-o FILE]                  a recorded campaign's live-view channels, for Foxglove
    cell bag info BAG                        what `ros2 bag info` prints for a bag
    cell bag recover BAG                     rebuild a bag whose recorder died, chunk by chunk
    cell bag filter BAG OUT [-e RE] [-x RE]  copy the selected topics into a new bag
    cell bag record [TOPIC...] [-a] [-e RE] [-x RE] [-o BAG]   record live topics until Ctrl-C
    cell bag play BAG [--rate R] [--loop] [--clock [HZ]] ...     publish a bag into the graph

Each verb belongs to the package that owns it: ``node`` and ``launch`` to cell_bringup
(:mod:`cell_bringup.cli`), ``bag`` to cell_bag (:mod:`cell_bag.cli`, which also has ``bag record``
and ``bag play`` as the executables ``bag_record`` and ``bag_play`` of a graph config), ``run``,
``report`` and ``redecide`` to this package. This module only assembles them.

Exit codes: 0 success; 1 a node failed (a required node exited, a node did
not stop cleanly); 2 a usage or config error; 3 nodes did not come up in time.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from cell_bringup import cli as bringup_cli
from cell_bringup.config import CELL_GRAPH
from cell_bringup.errors import CellError
from cell_common.errors import EXIT_USAGE
from orchestrator.procedure import HOLES_PER_PANEL, PAPER, PROTOCOLS


def cmd_run(args: argparse.Namespace) -> int:
    from pathlib import Path  # noqa: PLC0415

    from cell_campaign.campaign import CampaignOptions, run_campaign  # noqa: PLC0415 (pulls in matplotlib)

    if args.resume:
        return run_campaign(CampaignOptions(), resume=Path(args.resume))

    options = CampaignOptions(
        panels=args.panels, first_panel=args.first_panel, holes_per_panel=args.holes, seed=args.seed,
        scenario_file=args.scenario or '',
        theta1_mm=args.theta1, theta2_mm=args.theta2, initial_dataset_size=args.initial_dataset_size,
        real_time_factor=args.rtf, protocol=args.protocol, bag_images=not args.no_images,
        bag_raw_signals=not args.no_raw_signals, campaign_id=args.campaign_id or '', output=args.output or '',
        config=args.config, timeout_s=args.timeout, live=args.live)
    return run_campaign(options)


def cmd_report(args: argparse.Namespace) -> int:
    from cell_campaign.report import report_main  # noqa: PLC0415

    return report_main([str(args.run_dir), *(['--studies'] if args.studies else [])])


def cmd_bag(args: argparse.Namespace) -> int:
    from cell_bag.cli import main as bag_main  # noqa: PLC0415 (rclpy and mcap only for this verb)
    return bag_main(args.arguments)


def cmd_redecide(args: argparse.Namespace) -> int:
    from cell_campaign.redecide import redecide_main  # noqa: PLC0415 (torch only for this verb)
    return redecide_main(args.arguments)


# Where --live serves the cell when no address is given.
LIVE_DEFAULT = '127.0.0.1:8765'


def cmd_view(args: argparse.Namespace) -> int:
    from cell_view.offline import main as view_main  # noqa: PLC0415 (foxglove-sdk only for this verb)
    return view_main(args.arguments)


def _rtf(text: str) -> float:
    """``--rtf``: a real-time factor, or ``max`` (0: sim_clock's "as fast as the graph keeps up")."""
    if text.strip().lower() == 'max':
        return 0.0
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number or "max", got {text!r}') from None
    if value == 0.0:  # 0 means max to sim_clock; say it as max here
        raise argparse.ArgumentTypeError('0 is not a real-time factor; "max" runs the clock as fast as the graph '
                                         'keeps up')
    return value


def _add_run(verbs: Any) -> None:
    run = verbs.add_parser('run', help='the main job: a whole campaign on the simulated cell, recorded, with its '
                                       'report (runs/<campaign>/)')
    run.add_argument('--panels', type=int, default=7,
                     help=f'panels of {HOLES_PER_PANEL} holes (default 7, as the paper)')
    run.add_argument('--first-panel', type=int, default=1, help='first panel (default 1)')
    run.add_argument('--holes', type=int, default=HOLES_PER_PANEL,
                     help=f'holes per panel, the first ones (default all {HOLES_PER_PANEL})')
    run.add_argument('--seed', type=int, default=PAPER.seed, help='seed of the perturbations and the simulated process')
    run.add_argument('--scenario', help='scenario YAML merged over the default one (cell_sim)')
    run.add_argument('--theta1', type=float, default=PAPER.theta1_mm,
                     help='uncertainty threshold of Model 1, mm (default %(default)s, the paper\'s)')
    run.add_argument('--theta2', type=float, default=PAPER.theta2_mm,
                     help='uncertainty threshold of Model 2, mm (default %(default)s, the paper\'s)')
    run.add_argument('--initial-dataset-size', type=int, default=PAPER.initial_dataset_size,
                     help='cuts per model before predicting (default %(default)s, the paper\'s)')
    run.add_argument('--rtf', type=_rtf, default=0.0,
                     help='real-time factor of the simulated clock, or "max" (the default): as fast as the graph '
                          'keeps up, the devices pacing the clock')
    run.add_argument('--protocol', choices=PROTOCOLS, default=PAPER.protocol,
                     help='paper (default): every cut measured, the measured E1 corrects cut 2, the models learn '
                          'only the labels they request; closed-loop: the predicted E1 corrects cut 2 when the '
                          'model did not ask, every cut still measured for scoring; production: no measurement '
                          'beyond those requested')
    run.add_argument('--no-images', action='store_true', help='leave the camera images out of the bag')
    run.add_argument('--no-raw-signals', action='store_true', help="leave the DAQ's sample blocks out of the bag")
    run.add_argument('--campaign-id', help='campaign id (default: c<date>_<time>)')
    run.add_argument('-o', '--output', help='run folder to create (default: runs/<campaign id>)')
    run.add_argument('--config', default=CELL_GRAPH, help='graph config (default: %(default)s)')
    run.add_argument('--timeout', type=bringup_cli.positive_seconds, default=7200.0, metavar='S',
                     help='abort the campaign after this long (wall time, default 7200 s)')
    run.add_argument('--live', nargs='?', const=LIVE_DEFAULT, default='', metavar='HOST:PORT',
                     help='serve the running cell to Foxglove (WebSocket, default %(const)s; cell_view\'s '
                          'live_view node)')
    run.add_argument('--resume', metavar='RUN_DIR',
                     help='continue the campaign of this run folder that stopped (Ctrl-C, a killed launcher, a power '
                          'loss) from its journal, models and simulated world, into a new bag of the folder; the '
                          'other options are those it was started with')
    run.set_defaults(func=cmd_run)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog='cell', description=__doc__.split('\n\n')[0])
    verbs = top.add_subparsers(dest='verb', required=True, metavar='VERB')
    bringup_cli.add_verbs(verbs)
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

    view = verbs.add_parser('view', add_help=False, help="a recorded campaign's live-view channels (3D scene, "
                                                         'frames, plots) as an MCAP file for Foxglove '
                                                         '(cell view --help)')
    view.add_argument('arguments', nargs=argparse.REMAINDER)
    view.set_defaults(func=cmd_view)

    bags = verbs.add_parser('bag', add_help=False, help='rosbag2 bags, MCAP storage: info, recover, filter, '
                                                        'record, play (cell bag --help)')
    bags.add_argument('arguments', nargs=argparse.REMAINDER)
    bags.set_defaults(func=cmd_bag)
    return top


# The verbs whose own parsers read everything after the verb (argparse's REMAINDER would not
# take a leading option: `cell bag --help` was an error of the top parser).
DELEGATED_VERBS = {'redecide': cmd_redecide, 'view': cmd_view, 'bag': cmd_bag}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED_VERBS:
        args = argparse.Namespace(func=DELEGATED_VERBS[argv[0]], arguments=argv[1:])
    else:
        args = parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CellError as error:
        bringup_cli.print_error(str(error))
        return EXIT_USAGE


if __name__ == '__main__':
    sys.exit(main())
