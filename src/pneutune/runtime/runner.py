"""The real-time runner: the one closed loop of `pneutune.loop.runner`, re-exported for the runtime's users."""

from pneutune.loop.runner import (
    Controller,
    LoopSupervisor,
    RowSink,
    RunInterrupted,
    Runner,
    RunResult,
    Trip,
    Unsupervised,
)

__all__ = ["Controller", "LoopSupervisor", "RowSink", "RunInterrupted", "RunResult", "Runner", "Trip", "Unsupervised"]
