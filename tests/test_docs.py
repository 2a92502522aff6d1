"""The public API's examples run (doctest), and every backend and public entry point is documented."""
import doctest
import importlib

import pytest


@pytest.mark.parametrize("module", ["edema_verify.api", "edema_verify.scene", "edema_verify.solution",
                                    "edema_verify.backends.base"])
def test_examples_run(module):
    m = importlib.import_module(module)
    res = doctest.testmod(m, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0, res


def test_backend_contract_example_is_a_working_backend():
    """The minimal plug-in in the contract's docstring, executed as written."""
    import re
    from edema_verify.backends import base
    code = re.search(r"A minimal complete plug-in.*?::\n\n(.*?)\n\nA Solution", base.__doc__, re.S).group(1)
    ns = {}
    exec(compile("\n".join(line[4:] for line in code.splitlines()), "contract-example", "exec"), ns)
    from edema_verify.conformance import check_backend
    rep = check_backend(ns["Exact"](), checks=["rejects_bad_input", "honours_serves", "exact_small_strain"])
    assert rep.ok, rep.table()


def test_public_definitions_have_docstrings():
    from edema_verify import api, scene, solution
    from edema_verify.backends import base, collocation, fd, fd_dynamic, fem, fem_dynamic, spectral
    for obj in (api.solve, api.get_backend, scene.Scene, scene.Forcing, scene.from_dimensional, solution.Solution,
                solution.DynamicSolution, base.Backend, base.Backend.solve, fd.FDBackend, fem.FEMBackend,
                collocation.CollocationBackend, spectral.SpectralBackend, fd_dynamic.solve_dynamic,
                fem_dynamic.solve_dynamic):
        assert obj.__doc__ and len(obj.__doc__.strip()) > 20, obj
