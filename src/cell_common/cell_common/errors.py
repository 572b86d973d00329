"""The root of the cell's errors, and the exit codes of its command-line tools; each message names
what is wrong."""

# Exit codes of `cell` and its verbs: success; a node failed (a required node exited, a node did not
# stop cleanly); a usage or config error; nodes (or subscribers) did not come up in time.
EXIT_OK, EXIT_NODE_FAILED, EXIT_USAGE, EXIT_NOT_READY = 0, 1, 2, 3


class CellError(Exception):
    """Base of every error the ``cell`` tool reports without a traceback."""

    # The exit code of a command this error ends, where the command tells the kinds apart.
    exit_code = EXIT_USAGE


class ConfigError(CellError):
    """A graph config, parameter file or option is missing, unreadable or malformed."""


class GraphTimeoutError(CellError):
    """A bounded wait on the ROS graph (node, topic, service, action, message) ran out."""

    exit_code = EXIT_NOT_READY
