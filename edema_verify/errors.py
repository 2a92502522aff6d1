"""The error classes, at the bottom of the import graph (nothing here imports the project).

Every failure a user can see is one of these, and the CLI maps each to an exit code:

* :class:`ValidationError` — bad input (exit 2); the message names the parameter,
  what was given and the allowed range.
* :class:`Unsupported` — a backend cannot serve a scene (exit 2); never faked.
* :class:`ConvergenceError` — a solver did not converge or a tolerance was not met
  (exit 3); the message says what failed.
* :class:`NoSolution` — a :class:`ConvergenceError` that is a finding, not a solver
  failure: the steady problem has no solution there (past a fold of the solution
  branch); ``fold`` holds the fold's load.
"""
from __future__ import annotations

__all__ = ["ValidationError", "Unsupported", "ConvergenceError", "NoSolution"]


class ValidationError(ValueError):
    """Bad input: the message names the parameter and its allowed range."""


class Unsupported(Exception):
    """The backend cannot serve this scene (CLI exit 2)."""


class ConvergenceError(RuntimeError):
    """A solver did not converge; the message says what failed."""


class NoSolution(ConvergenceError):
    """No steady solution exists: the load is past a fold (limit point) of the branch."""

    def __init__(self, message, fold=None):
        super().__init__(message)
        self.fold = fold
