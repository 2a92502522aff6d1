#!/usr/bin/env python
"""Mutation score of the test suite (issue #25, item 3), with mutmut 3.10.

    python tools/mutation.py                       # every default module, configured samples
    python tools/mutation.py --modules physics norms --sample 0 --max-children 1

Before/after a round of mutant-killing tests (what the issue #25 report did)::

    python tools/mutation.py --exclude-tests tests/test_mutants.py    # the suite's own score
    python tools/mutation.py --keep-source --rerun-survivors          # with tests/test_mutants.py
    python tools/mutation.py --report-only                            # the table again

mutmut 3 mutates files under ``./`` (or ``src/``) and imports them from ``mutants/`` by the
path-derived dotted name, so it cannot mutate ``backends/fd.py`` as ``edema_verify.backends.fd``.
This script therefore builds, per module, a staging copy laid out by import path::

    WORKDIR/<key>/edema_verify/...            (the package)
    WORKDIR/<key>/edema_verify/backends/...   (copied from backends/)
    WORKDIR/<key>/edema_verify/manufactured/  (copied from manufactured/)
    WORKDIR/<key>/tests/...                   (the tests, plus a generated kit test file)
    WORKDIR/<key>/pyproject.toml              (the repo's, plus a generated [tool.mutmut])

and runs ``mutmut run`` there with ``only_mutate`` set to that one module and the test
selection configured for it (its own tests plus the conformance kit's quick checks on one
backend, as ``tests/test_zz_mutation_kit.py``). It never writes into the repository; the
workdir must lie outside it.

Configuration: the ``[tool.edema-mutation]`` table of the repository's pyproject.toml, over the
built-in ``DEFAULTS`` below (the same module settings, no judged-equivalent mutants: those live in
the table only); ``--print-config`` prints the effective configuration as that table. Per module: ``path`` (repo-relative), ``tests`` (pytest paths / node ids),
``kit_backend`` and ``kit_checks`` (the conformance checks run quick on that backend),
``sample``; per module under ``equivalent``: mutant names judged equivalent by hand, with the
reason, excluded from the score's denominator (a listed mutant that is killed counts as killed).

Sampling: ``--sample N`` (or ``sample``) runs a seeded random subset of N mutants per module (a
seeded shuffle, so a larger sample extends a smaller one); the score is then reported with a
95 % Wilson interval. Statuses: killed, timeout (counted as detected), survived, no tests (no
selected test calls the mutated function), suspicious (segfault, interrupted), not checked.
Verdicts are kept in ``<stage>/verdicts.json`` as well as mutmut's meta files (see ``results``).

One worker by default; the mutant runs are pinned to one BLAS/OpenMP thread. mutmut forks each
mutant's test run from a process that has already run the tests, so the staged tests' conftest.py
gets a generated session hook that clears the package's functools caches (else a mutant of a
cached function, e.g. spectral's ``cheb`` or ``_geometry``, would be handed the original's results
and "survive" untested).
"""
from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

try:
    import tomllib
except ImportError:                     # pragma: no cover (Python < 3.11)
    tomllib = None

REPO = Path(__file__).resolve().parent.parent

_KIT_FD = ["rejects_bad_input", "honours_serves", "exact_small_strain", "manufactured_convergence",
           "properties", "agrees_with_spectral"]
_KIT_SPECTRAL = ["rejects_bad_input", "honours_serves", "exact_small_strain", "manufactured_convergence",
                 "properties"]

#: identical to the pyproject snippet given in the issue #25 report; used when the table is absent
DEFAULTS = {
    "workdir": "/tmp/edema-mutation",
    "max_children": 1,
    "seed": 25,
    "sample": 0,                       # default per module; 0: every mutant
    "timeout_multiplier": 3.0,         # CPU limit per mutant: (covering tests' time + constant) * 2 * multiplier
    "timeout_constant": 2.0,
    # "-m not slow" replaces the repo's addopts marker filter, so that the quick convergence tests
    # and the kit's manufactured_convergence check (marked "convergence") are in the selection
    "pytest_args": ["-p", "no:cacheprovider", "-q", "-m", "not slow"],
    "refresh_tests": ["tests/test_mutants.py", "tests/test_mutants_axisym.py"],   # with --keep-source: re-copied
    "order": ["physics", "norms", "quantities", "certify", "exact", "fd", "spectral", "axisym"],
    "default_modules": ["physics", "norms", "quantities", "certify", "exact", "fd", "spectral"],
    "modules": {
        "physics": {"path": "edema_verify/physics.py",
                    "tests": ["tests/test_physics.py", "tests/test_derived.py", "tests/test_mutants.py"],
                    "kit_backend": "spectral", "kit_checks": _KIT_SPECTRAL},
        "norms": {"path": "edema_verify/norms.py",
                  "tests": ["tests/test_fd.py", "tests/test_spectral.py", "tests/test_derived.py",
                            "tests/test_mutants.py"],
                  "kit_backend": "spectral", "kit_checks": _KIT_SPECTRAL},
        "quantities": {"path": "edema_verify/quantities.py",
                       "tests": ["tests/test_fd.py", "tests/test_spectral.py", "tests/test_mutants.py"],
                       "kit_backend": "spectral", "kit_checks": _KIT_SPECTRAL},
        "certify": {"sample": 300, "path": "edema_verify/certify.py",
                    "tests": ["tests/test_fd.py", "tests/test_spectral.py", "tests/test_certify_speed.py",
                              "tests/test_mutants.py"],
                    "kit_backend": "spectral", "kit_checks": _KIT_SPECTRAL},
        "exact": {"sample": 400, "path": "edema_verify/exact.py",
                  "tests": ["tests/test_exact.py", "tests/test_derived.py", "tests/test_fd.py",
                            "tests/test_mutants.py"],
                  "kit_backend": "spectral", "kit_checks": _KIT_SPECTRAL},
        "fd": {"sample": 400, "path": "backends/fd.py",
               "tests": ["tests/test_fd.py", "tests/test_mutants.py"],
               "kit_backend": "fd", "kit_checks": _KIT_FD},
        "spectral": {"sample": 400, "path": "backends/spectral.py",
                     "tests": ["tests/test_spectral.py", "tests/test_mutants.py"],
                     "kit_backend": "spectral", "kit_checks": _KIT_SPECTRAL},
        "axisym": {"sample": 100, "path": "backends/axisym.py",
                   "tests": ["tests/test_axisym.py", "tests/test_mutants.py", "tests/test_mutants_axisym.py"],
                   "kit_backend": "axisym", "kit_checks": ["rejects_bad_input", "honours_serves",
                                                           "exact_small_strain"]},
    },
    # mutant name -> reason, per module, judged by hand: kept in pyproject.toml's table only (one place)
    "equivalent": {},
}

#: repo directory -> directory inside the staged package
PACKAGE_DIRS = {"edema_verify": "edema_verify", "backends": "edema_verify/backends",
                "manufactured": "edema_verify/manufactured"}

STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 34: "skipped",
          36: "timeout", 24: "timeout", -24: "timeout", 152: "timeout", 255: "timeout",
          37: "killed", None: "not checked"}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(v)


def config_toml(cfg: dict = DEFAULTS) -> str:
    """The ``[tool.edema-mutation]`` table equal to ``cfg`` (``--print-config``)."""
    out = ["[tool.edema-mutation]"]
    out += [f"{k} = {_toml_value(v)}" for k, v in cfg.items() if not isinstance(v, dict)]
    for name, mod in cfg["modules"].items():
        out += ["", f"[tool.edema-mutation.modules.{name}]"]
        out += [f"{k} = {_toml_value(v)}" for k, v in mod.items()]
    for name, eq in cfg["equivalent"].items():
        out += ["", f"[tool.edema-mutation.equivalent.{name}]"]
        out += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in eq.items()]
    return "\n".join(out) + "\n"


def load_config(repo: Path = REPO) -> dict:
    cfg = json.loads(json.dumps(DEFAULTS))
    py = repo / "pyproject.toml"
    if tomllib is not None and py.exists():
        table = tomllib.loads(py.read_text("utf-8")).get("tool", {}).get("edema-mutation")
        if table:
            for k, v in table.items():
                if k == "modules":
                    for name, mod in v.items():
                        cfg["modules"].setdefault(name, {}).update(mod)
                else:
                    cfg[k] = v
    return cfg


def staged_path(path: str) -> str:
    """``backends/fd.py`` -> ``edema_verify/backends/fd.py`` (the path by import name)."""
    top, _, rest = path.partition("/")
    return f"{PACKAGE_DIRS[top]}/{rest}" if top in PACKAGE_DIRS else path


def _toml_list(xs) -> str:
    return "[" + ", ".join(json.dumps(str(x)) for x in xs) + "]"


def _ignore(_d, names):
    return [n for n in names if n in ("__pycache__", ".pytest_cache", ".hypothesis") or n.endswith(".pyc")]


def stage(repo: Path, stage_dir: Path, key: str, cfg: dict, keep_source=False, exclude_tests=()) -> None:
    """Write the staging copy for module ``key``: the package laid out by import path, the tests
    (less ``exclude_tests``), the kit test file and the pyproject. ``keep_source`` keeps an
    earlier staged snapshot of the package (so that mutant names stay those of the first run while
    the repository's working tree moves on) and refreshes only the tests."""
    mod = cfg["modules"][key]
    stage_dir.mkdir(parents=True, exist_ok=True)
    keep_source = keep_source and (stage_dir / "edema_verify").exists() and (stage_dir / "tests").exists()
    if keep_source:
        # the snapshot stays; only the test files of the selection that it lacks, and the
        # mutant-killing tests, come from the repository
        for t in mod["tests"]:
            src, dst = repo / t.split("::")[0], stage_dir / t.split("::")[0]
            if src.exists() and (not dst.exists() or t.split("::")[0] in cfg.get("refresh_tests", [])):
                shutil.copy2(src, dst)
    else:
        for sub in ("edema_verify", "tests"):
            if (stage_dir / sub).exists():
                shutil.rmtree(stage_dir / sub)
        for top, dest in PACKAGE_DIRS.items():
            shutil.copytree(repo / top, stage_dir / dest, ignore=_ignore, dirs_exist_ok=True)
        shutil.copytree(repo / "tests", stage_dir / "tests", ignore=_ignore)
    for t in exclude_tests:
        (stage_dir / t).unlink(missing_ok=True)
    _clear_caches_hook(stage_dir / "tests" / "conftest.py")
    checks = list(mod.get("kit_checks") or [])
    if checks:
        (stage_dir / "tests" / "test_zz_mutation_kit.py").write_text(
            '"""Generated by tools/mutation.py: the conformance kit\'s quick checks on one backend."""\n'
            "from edema_verify.conformance import parametrize_checks\n\n\n"
            f"@parametrize_checks({mod['kit_backend']!r}, {checks!r}, quick=True)\n"
            "def test_kit(check):\n    check()\n", "utf-8")
    tests = [t for t in mod["tests"] if (stage_dir / t.split("::")[0]).exists()]
    if checks:
        tests.append("tests/test_zz_mutation_kit.py")
    target = staged_path(mod["path"])
    pyproject = (repo / "pyproject.toml").read_text("utf-8")
    pyproject += (
        "\n\n# ---- generated by tools/mutation.py for the staging copy ----\n[tool.mutmut]\n"
        'source_paths = ["edema_verify"]\n'
        f"only_mutate = {_toml_list([target])}\n"
        f"pytest_add_cli_args = {_toml_list(cfg['pytest_args'])}\n"
        f"pytest_add_cli_args_test_selection = {_toml_list(tests)}\n"
        f"timeout_multiplier = {float(cfg['timeout_multiplier'])}\n"
        f"timeout_constant = {float(cfg['timeout_constant'])}\n"
        "use_git_change_detection = false\n"
    )
    (stage_dir / "pyproject.toml").write_text(pyproject, "utf-8")


_CACHE_HOOK = '''

# ---- generated by tools/mutation.py for the staging copy ----
# mutmut runs each mutant's tests in a process forked from one that has already run them, so a
# functools cache (spectral's cheb, _geometry, _barycentric, ...) would hand the mutant the
# original code's results and the mutant would "survive" untested: clear every cache of the
# package at the start of each session.
def pytest_sessionstart(session):
    import sys
    for _name, _mod in list(sys.modules.items()):
        if _name == "edema_verify" or _name.startswith("edema_verify."):
            for _obj in list(vars(_mod).values()):
                if callable(getattr(_obj, "cache_clear", None)) and hasattr(_obj, "cache_info"):
                    _obj.cache_clear()
'''


def _clear_caches_hook(conftest: Path) -> None:
    """Append the cache-clearing session hook to the staged tests' conftest.py (once)."""
    text = conftest.read_text("utf-8") if conftest.exists() else ""
    if "def pytest_sessionstart" in text and "generated by tools/mutation.py" in text:
        return
    if "def pytest_sessionstart" in text:
        raise RuntimeError(f"{conftest} defines pytest_sessionstart; tools/mutation.py cannot add its own")
    conftest.write_text(text + _CACHE_HOOK, "utf-8")


def _env() -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    return env


def _mutmut(stage_dir: Path, *args, log=None) -> int:
    cmd = [sys.executable, "-m", "mutmut", *args]
    with open(log, "a") if log else open(os.devnull, "w") as out:
        out.write(f"\n$ {' '.join(cmd[:8])}{' ...' if len(cmd) > 8 else ''}\n")
        out.flush()
        return subprocess.call(cmd, cwd=stage_dir, env=_env(), stdout=out, stderr=subprocess.STDOUT)


_GENERATE = """
import os
from mutmut.configuration import config, get_mutants_dir
from mutmut.mutation.trampoline import set_mutant_under_test
from mutmut.utils.file_utils import copy_src_dir, copy_also_copy_files
from mutmut.__main__ import create_mutants
config(); os.makedirs(get_mutants_dir(), exist_ok=True)
set_mutant_under_test("mutant_generation")
copy_src_dir(); copy_also_copy_files(); create_mutants(1)
"""


def generate(stage_dir: Path, log) -> None:
    """Only generate the mutants (mutmut's own first step), so that they can be listed and sampled."""
    with open(log, "a") as out:
        subprocess.check_call([sys.executable, "-c", _GENERATE], cwd=stage_dir, env=_env(), stdout=out,
                              stderr=subprocess.STDOUT)


def results(stage_dir: Path, target: str) -> dict:
    """Exit code per mutant name: mutmut's meta file, merged into this script's own record
    ``<stage>/verdicts.json``. mutmut forgets verdicts when tests are added (it resets the functions
    the new tests call); a verdict it no longer has is kept from the record. Adding tests cannot
    revive a killed mutant, so the merge is safe; ``--fresh`` discards both."""
    meta = stage_dir / "mutants" / (target + ".meta")
    record = stage_dir / "verdicts.json"
    codes = json.loads(meta.read_text("utf-8"))["exit_code_by_key"] if meta.exists() else {}
    old = json.loads(record.read_text("utf-8")) if record.exists() else {}
    merged = {k: (v if v is not None else old.get(k)) for k, v in codes.items()}
    if merged:
        record.write_text(json.dumps(merged, indent=0, sort_keys=True), "utf-8")
    return merged


def wilson(k: int, n: int, z: float = 1.96):
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def tally(codes: dict, chosen, equivalent: dict) -> dict:
    row = {"total": len(codes), "run": 0, "killed": 0, "survived": 0, "timeout": 0, "no tests": 0,
           "suspicious": 0, "equivalent": 0, "not checked": 0, "survivors": [], "equivalents": []}
    for name in chosen:
        st = STATUS.get(codes.get(name), "suspicious")
        if st == "not checked":
            row["not checked"] += 1
            continue
        row["run"] += 1
        if name in equivalent and st != "killed":
            row["equivalent"] += 1
            row["equivalents"].append(name)
            continue
        if st == "skipped":
            st = "suspicious"
        row[st] += 1
        if st in ("survived", "no tests", "suspicious"):
            row["survivors"].append(f"{name} ({st})")
    # a timeout is a detection (the mutant hangs the solver or blows the budget): counted as killed
    denom = row["run"] - row["equivalent"]
    k = row["killed"] + row["timeout"]
    row["score"] = k / denom if denom else float("nan")
    row["ci"] = wilson(k, denom)
    return row


def print_table(rows: dict, sampled: bool) -> None:
    head = f"{'module':<11}{'mutants':>8}{'run':>6}{'killed':>8}{'surv':>6}{'t/o':>5}{'no-test':>8}" \
           f"{'susp':>6}{'equiv':>6}{'score':>8}" + ("   95% CI" if sampled else "")
    print(head)
    print("-" * len(head))
    for key, r in rows.items():
        ci = f"   [{r['ci'][0]:.1%}, {r['ci'][1]:.1%}]" if sampled and r["run"] < r["total"] else ""
        print(f"{key:<11}{r['total']:>8}{r['run']:>6}{r['killed']:>8}{r['survived']:>6}{r['timeout']:>5}"
              f"{r['no tests']:>8}{r['suspicious']:>6}{r['equivalent']:>6}{r['score']:>8.1%}{ci}")
    print("score = (killed + timed out) / (run - equivalent); not-checked mutants are not counted;"
          + (" 95% CI: Wilson interval of the sampled score" if sampled else ""))
    for key, r in rows.items():
        if r["survivors"]:
            print(f"\n{key}: survivors ({len(r['survivors'])}): " + ", ".join(r["survivors"]))
        if r["equivalents"]:
            print(f"{key}: judged equivalent: " + ", ".join(r["equivalents"]))


def main(argv=None) -> int:
    cfg = load_config()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--modules", nargs="+", default=None, help=f"of {', '.join(cfg['order'])}")
    ap.add_argument("--max-children", type=int, default=cfg["max_children"])
    ap.add_argument("--sample", type=int, default=None,
                    help="mutants per module, overriding the configured sizes (0: all)")
    ap.add_argument("--seed", type=int, default=cfg["seed"])
    ap.add_argument("--workdir", default=cfg["workdir"])
    ap.add_argument("--fresh", action="store_true", help="discard earlier mutmut results in the workdir")
    ap.add_argument("--report-only", action="store_true", help="tabulate the results already in the workdir")
    ap.add_argument("--mutants", nargs="+", default=None,
                    help="re-run these mutant names (or globs) only, in their modules")
    ap.add_argument("--json", default=None, help="also write the table as JSON to this file")
    ap.add_argument("--exclude-tests", nargs="+", default=[], metavar="PATH",
                    help="leave these test files out of the staged copy (e.g. tests/test_mutants.py, "
                         "for the score before the tests written against survivors)")
    ap.add_argument("--rerun-survivors", action="store_true",
                    help="re-run the mutants of the run (sample) that were not killed, e.g. after adding tests")
    ap.add_argument("--keep-source", action="store_true",
                    help="reuse the staged snapshot (source and tests) of an earlier run; copy in only "
                         "the selection's test files it lacks and refresh_tests (tests/test_mutants.py)")
    ap.add_argument("--print-config", action="store_true",
                    help="print the built-in defaults as the [tool.edema-mutation] TOML table and exit")
    a = ap.parse_args(argv)
    if a.print_config:
        print(config_toml(load_config()), end="")
        return 0
    modules = a.modules or cfg["default_modules"]
    bad = [m for m in modules if m not in cfg["modules"]]
    if bad:
        ap.error(f"unknown module {bad[0]!r}; modules: {', '.join(cfg['modules'])}")
    workdir = Path(a.workdir).resolve()
    if workdir == REPO or REPO in workdir.parents:
        ap.error("the workdir must be outside the repository")
    workdir.mkdir(parents=True, exist_ok=True)

    rows, t_all, sampled, failed = {}, time.time(), False, []
    for key in modules:
        mod, sdir = cfg["modules"][key], workdir / key
        target = staged_path(mod["path"])
        log = workdir / f"{key}.log"
        equivalent = dict(cfg.get("equivalent", {}).get(key, {}))
        t0 = time.time()
        if not a.report_only:
            if a.fresh:
                if (sdir / "mutants").exists():
                    shutil.rmtree(sdir / "mutants")
                (sdir / "verdicts.json").unlink(missing_ok=True)
            stage(REPO, sdir, key, cfg, keep_source=a.keep_source, exclude_tests=a.exclude_tests)
            generate(sdir, log)
        codes = results(sdir, target)
        names = sorted(codes, key=lambda n: (n.rsplit("__mutmut_", 1)[0], int(n.rsplit("_", 1)[1])))
        n_sample = a.sample if a.sample is not None else int(mod.get("sample", cfg["sample"]) or 0)
        if n_sample and n_sample < len(names):
            # a seeded shuffle, so that a larger sample extends a smaller one
            order = list(names)
            random.Random(f"{a.seed}:{key}").shuffle(order)
            pool = sorted(order[:n_sample], key=names.index)
        else:
            pool = names
        sampled = sampled or len(pool) < len(names)
        if a.mutants:
            todo = [n for n in names if any(fnmatch.fnmatch(n, p) for p in a.mutants)]
        elif a.rerun_survivors:
            todo = [n for n in pool if STATUS.get(codes.get(n), "suspicious") not in ("killed", "not checked")]
        else:
            todo = [n for n in pool if codes.get(n) is None]
        if not a.report_only and todo:
            print(f"{key}: {len(names)} mutants, {len(pool)} in the "
                  f"{'sample (seed ' + str(a.seed) + ')' if len(pool) < len(names) else 'run'}, "
                  f"running {len(todo)} now, log {log}", flush=True)
            rc = _mutmut(sdir, "run", "--max-children", str(a.max_children), *todo, log=log)
            if rc != 0:                   # e.g. the staged tests fail unmutated: nothing was graded
                failed.append(key)
                print(f"{key}: mutmut exited with {rc} (see {log}); the verdicts below are not this run's",
                      file=sys.stderr, flush=True)
            codes = results(sdir, target)
        rows[key] = tally(codes, pool, equivalent)
        rows[key]["seconds"] = round(time.time() - t0)
        if not a.report_only:
            print(f"{key}: done in {rows[key]['seconds']} s", flush=True)
    print(f"\nmutmut 3.10, {a.max_children} worker(s); "
          + (f"seeded sample (seed {a.seed}) where run < mutants; " if sampled else "all mutants; ")
          + f"wall {round(time.time() - t_all)} s\n")
    print_table(rows, sampled)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=list), "utf-8")
    if failed:
        print(f"mutmut failed for {', '.join(failed)}: not graded", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
