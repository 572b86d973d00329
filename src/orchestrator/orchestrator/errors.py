"""The orchestrator's errors."""

from __future__ import annotations


class OrchestratorError(Exception):
    """Base of the orchestrator's errors."""


class JournalError(OrchestratorError):
    """The campaign journal cannot be written or read back."""


class StepError(OrchestratorError):
    """A call to the cell failed: ``step`` names it, ``reason`` says why.

    ``retryable`` is true when nothing happened in the cell (a server absent, a goal refused before
    it started, a timeout waiting for an answer to an idempotent request), so calling again is safe.
    """

    def __init__(self, step: str, reason: str, *, retryable: bool = True) -> None:
        super().__init__(f'{step}: {reason}')
        self.step, self.reason, self.retryable = step, reason, retryable


class CutLostError(StepError):
    """The drive died during a cut: the tool stopped somewhere in the hole, nobody knows where.

    Never repeated (the cut may have gone deep); the hole is measured instead and its signals,
    cut short, are not learnt.
    """

    def __init__(self, reason: str) -> None:
        super().__init__('cut', reason, retryable=False)


class AbortRequestedError(OrchestratorError):
    """The operator asked to abort the campaign."""


class FaultError(OrchestratorError):
    """The campaign cannot go on: a step failed after its retries (``reason`` names it)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason
