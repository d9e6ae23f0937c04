"""Quasi-static multi-contact transition planner (Zhang, Lin, Hong: complementarity constraints).

Build the nonlinear program once (:func:`planner.problem.build_problem`), then solve it from
several initial guesses with a relaxation homotopy (:func:`planner.solve.plan_transition`).
"""

import logging

from planner.errors import InfeasibleProblem, PlannerError, SolverFailed

__all__ = ["InfeasibleProblem", "PlannerError", "SolverFailed"]

logging.getLogger(__name__).addHandler(logging.NullHandler())
