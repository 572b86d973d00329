"""The root of the cell's errors; each message names what is wrong."""


class CellError(Exception):
    """Base of every error the ``cell`` tool reports without a traceback."""


class GraphTimeoutError(CellError):
    """A bounded wait on the ROS graph (node, topic, service, action, message) ran out."""
