"""The bag library's errors."""

from __future__ import annotations

from cell_common.errors import CellError


class BagError(CellError):
    """A bag that cannot be written or read; the message names the path and the reason."""


class UnknownTypeError(BagError):
    """A message type whose definition is not installed (the message names the type)."""
