"""Atomic output directories: a verb writes into a hidden temporary sibling that
replaces ``out`` only when everything is written; on any failure it is removed,
so nothing half-written is left on disk.

``out`` may be a new path, an empty directory, or an earlier output of this suite
(recognised by its :data:`MARKER` file); anything else — the current directory, a
source tree, a file — is refused with a ValidationError before any work is done, and
never deleted."""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

from .errors import ValidationError

__all__ = ["atomic_directory", "MARKER", "check_replaceable", "write_csv", "write_json"]

#: the file that marks a directory as this suite's output (and so replaceable)
MARKER = ".edema-verify-output"


def check_replaceable(out) -> str:
    """The absolute path of ``out`` if an output may be written there, else ValidationError."""
    if not isinstance(out, (str, os.PathLike)) or not str(out).strip():
        raise ValidationError(f"--out must name a directory, got {out!r}")
    path = os.path.abspath(out)
    if os.path.lexists(path):
        if not os.path.isdir(path) or os.path.islink(path):
            raise ValidationError(f"--out {out!r} exists and is not a directory")
        if os.listdir(path) and not os.path.isfile(os.path.join(path, MARKER)):
            raise ValidationError(f"--out {out!r} is a non-empty directory that is not an edema-verify output "
                                  "(it would be replaced): name a new or empty directory")
    cwd = os.path.abspath(os.getcwd())
    if os.path.commonpath([path, cwd]) == path:
        raise ValidationError(f"--out {out!r} is the current directory or one of its parents")
    return path


@contextlib.contextmanager
def atomic_directory(out, prefix=".edema-"):
    out = check_replaceable(out)
    parent = os.path.dirname(out) or "."
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=prefix, dir=parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)           # mkdtemp's 0700 would outlive the rename
    try:
        yield tmp
        with open(os.path.join(tmp, MARKER), "w") as fh:
            fh.write("written by edema-verify; this directory is replaced when the same --out is used again\n")
        out = check_replaceable(out)          # again: it may have changed while the work ran
        if os.path.exists(out):
            shutil.rmtree(out)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)


def write_csv(path, rows, fields=None):
    """Rows (dicts) as a CSV file: JSON-safe values (:func:`~edema_verify.jsonio.jsonable`), nested
    dicts and lists as their text, ``fields`` (default: every key, in first-seen order) as columns."""
    import csv
    from .jsonio import jsonable
    rows = [jsonable(r) for r in rows]
    fields = fields or list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (v if not isinstance(v, (dict, list)) else str(v)) for k, v in r.items()})
    return path


def write_json(path, obj):
    """``obj`` as JSON (:func:`~edema_verify.jsonio.jsonable`: numpy to Python, ±inf as "inf"/"-inf")."""
    import json
    from .jsonio import jsonable
    with open(path, "w") as fh:
        json.dump(jsonable(obj), fh, indent=1)
    return path
