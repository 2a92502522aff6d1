"""Atomic output directories: a verb writes into a hidden temporary sibling that
replaces ``out`` only when everything is written; on any failure it is removed,
so nothing half-written is left on disk."""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

__all__ = ["atomic_directory"]


@contextlib.contextmanager
def atomic_directory(out, prefix=".edema-"):
    out = os.path.abspath(out)
    parent = os.path.dirname(out) or "."
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=prefix, dir=parent)
    try:
        yield tmp
        if os.path.exists(out):
            shutil.rmtree(out)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
