"""The bring-up's verbs of the ``cell`` command (:mod:`cell_campaign.cli` assembles it):

    cell node PACKAGE EXECUTABLE [ARGS...]   run one node, as `ros2 run` does
    cell launch CONFIG [--check]             run a graph config until Ctrl-C

Exit codes: 0 success; 1 a node failed (a required node exited, a node did
not stop cleanly); 2 a usage or config error; 3 nodes did not come up in time.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
from typing import Any

from cell_bringup.ament import find_executable, package_executables, resolve_path
from cell_bringup.config import GraphConfig, load_config, with_parameter_files
from cell_bringup.errors import ConfigError, NodeNotReadyError, RequiredNodeExitedError
from cell_bringup.graph import GraphProbe
from cell_bringup.launcher import Launcher
from cell_bringup.process import child_environment
from cell_common.errors import EXIT_NODE_FAILED, EXIT_OK
from cell_common.stop import StopRequest, stop_on_signals


def print_error(message: str) -> None:
    print(f'cell: error: {message}', file=sys.stderr, flush=True)


def cmd_node(args: argparse.Namespace) -> int:
    """Replace this process with the node's executable (same pid, signals go straight to it)."""
    # `cell node PKG --list` too: the arguments' REMAINDER takes a --list after the package.
    if args.list or (args.executable is None and args.arguments == ['--list']):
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
    with stop_on_signals() as stop:
        return _launch(config, stop, check=check, ready_timeout_s=ready_timeout_s)


def _launch(config: GraphConfig, stop: StopRequest, *, check: bool, ready_timeout_s: float | None) -> int:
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
    except (NodeNotReadyError, RequiredNodeExitedError) as error:
        print_error(str(error))
        code = error.exit_code
    finally:
        results = launcher.shutdown()
        probe.close()
    unclean = [r for r in results if not r.clean]
    if unclean and code == EXIT_OK:
        print_error('node(s) did not stop cleanly: ' + ', '.join(
            f'{r.name} (exit code {r.returncode}{", needed SIGKILL" if r.signal == "SIGKILL" else ""})'
            for r in unclean))
        code = EXIT_NODE_FAILED
    if code == EXIT_OK:
        print(f'[cell launch] all {len(results)} nodes stopped cleanly', flush=True)
    return code


def cmd_launch(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    if args.params_file:
        config = with_parameter_files(config, [resolve_path(f, pathlib.Path.cwd()) for f in args.params_file])
    return launch(config, check=args.check, ready_timeout_s=args.ready_timeout)


def positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f'expected a positive number of seconds, got {text!r}')
    return value


def add_verbs(verbs: Any) -> None:
    """The bring-up's verbs of the ``cell`` command: ``node`` and ``launch``."""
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
    launch.add_argument('--ready-timeout', type=positive_seconds, metavar='S',
                        help="seconds for every node to appear (default: the config's ready_timeout_s)")
    launch.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='a ROS 2 parameter file given to every node after its own (as ros2 launch '
                             'passes one): e.g. the node_parameters.yaml of a `cell run` on another host')
    launch.set_defaults(func=cmd_launch)
