"""The real-time runner: the one closed loop of `pneutune.loop.runner`, re-exported where the runtime's users find it."""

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
