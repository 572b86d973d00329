"""The errors of cell_bringup; each message names what is wrong (the root is the runtime's)."""

from cell_common.errors import EXIT_NODE_FAILED, EXIT_NOT_READY, CellError, ConfigError, GraphTimeoutError

__all__ = ['CellError', 'ConfigError', 'ExecutableNotFoundError', 'GraphTimeoutError', 'NodeNotReadyError',
           'PackageNotFoundError', 'RequiredNodeExitedError']


class PackageNotFoundError(CellError):
    """A package is not in the ament index."""


class ExecutableNotFoundError(CellError):
    """A package has no such executable."""


class NodeNotReadyError(CellError):
    """Nodes did not appear in the ROS graph in time."""

    exit_code = EXIT_NOT_READY


class RequiredNodeExitedError(CellError):
    """A node marked ``required`` exited."""

    exit_code = EXIT_NODE_FAILED

