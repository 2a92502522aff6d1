"""``edema-verify``: a thin argparse layer over the API (shared/INTERFACE.md).

Exit codes: 0 solved; 2 bad input (a path that cannot be read or written included) or a
scene the backend cannot serve; 3 the solver did not converge (or a numerical library
failed under it); 1 a verb's own verdict (``stress``: a silent wrong answer; ``check``: a
failing field).
Errors are one line on stderr, never a traceback (``EDEMA_DEBUG=1`` shows it).
Output piped into a program that stops reading (``| head``) ends quietly.
"""
from __future__ import annotations

import argparse
import os
import sys

# Single-threaded BLAS unless the user chose otherwise (set before numpy loads it): the suite's
# dense factorisations are small (spectral: a few hundred unknowns), and OpenBLAS's threads
# busy-wait on a shared machine (a 200×200 LU took 0.25 s with 2 threads, 0.3 ms with 1).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from .errors import ConvergenceError, Unsupported, ValidationError

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2 through :func:`main`, no usage dump)."""

    def error(self, message):
        raise ValidationError(f"{self.prog}: {message}")


def build_parser():
    ap = _Parser(prog="edema-verify", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="verb", required=True)
    from . import verbs           # every verb: import errors must surface, not drop verbs silently
    verbs.register(sub)
    return ap


_NUMERICAL = (ArithmeticError, np.linalg.LinAlgError, MemoryError)


def main(argv=None) -> int:
    import warnings
    if not os.environ.get("EDEMA_DEBUG"):
        warnings.simplefilter("ignore")      # numerical warnings are not errors: the checks decide
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:                  # --help
        return 2 if e.code not in (0, None) else 0
    except ValidationError as exc:
        _err(f"edema-verify: error: {exc}")
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValidationError, Unsupported) as exc:
        _err(f"edema-verify: error: {exc}")
        return 2
    except ConvergenceError as exc:
        _err(f"edema-verify: not converged: {exc}")
        return 3
    except BrokenPipeError:
        # the reader went away (``| head``): stop quietly, and keep the interpreter's
        # final flush of stdout from raising again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        _err("edema-verify: interrupted")
        return 130
    except OSError as exc:                   # a path given cannot be read or written (--out a file, ...)
        if os.environ.get("EDEMA_DEBUG"):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        _err(f"edema-verify: error: {where}{exc.strerror or _one_line(exc)}")
        return 2
    except _NUMERICAL as exc:
        if os.environ.get("EDEMA_DEBUG"):
            raise
        _err(f"edema-verify: not converged: numerical failure ({type(exc).__name__}: {_one_line(exc)})")
        return 3


def _one_line(exc):
    return " ".join(str(exc).split())[:300]


def _err(msg):
    """One line on stderr: line breaks become spaces, other control characters (a user's
    argument may carry any) are escaped."""
    text = " ".join(str(msg).splitlines())
    print("".join(c if c.isprintable() else repr(c)[1:-1] for c in text), file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
