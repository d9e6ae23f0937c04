"""Planner exceptions.

PlannerError (SilviaError)
 +-- InfeasibleProblem  no start found a plan; carries the constraint family that stopped it
 +-- SolverFailed       IPOPT failed for a reason other than infeasibility (carries its status)
"""

from __future__ import annotations

from silvia.errors import SilviaError


class PlannerError(SilviaError):
    """Root of planner errors."""


class InfeasibleProblem(PlannerError):
    exit_code = 1

    def __init__(self, message: str, *, families: list[str] | None = None):
        self.families = families or []
        super().__init__(message)


class SolverFailed(PlannerError):
    exit_code = 1

    def __init__(self, message: str, *, status: str | None = None):
        self.status = status
        super().__init__(message)
