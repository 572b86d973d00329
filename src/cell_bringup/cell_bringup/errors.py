"""The errors of cell_bringup; each message names what is wrong."""


class CellError(Exception):
    """Base of every error the ``cell`` tool reports without a traceback."""


class ConfigError(CellError):
    """A graph config or parameter file is missing, unreadable or malformed."""


class PackageNotFoundError(CellError):
    """A package is not in the ament index."""


class ExecutableNotFoundError(CellError):
    """A package has no such executable."""


class NodeNotReadyError(CellError):
    """Nodes did not appear in the ROS graph in time."""


class RequiredNodeExitedError(CellError):
    """A node marked ``required`` exited."""


class GraphTimeoutError(CellError):
    """A bounded wait on the ROS graph (node, topic, service, action, message) ran out."""
