"""The backend contract, and the bookkeeping every backend shares.

A backend is a subclass of :class:`Backend`. It must

1. set ``name`` (its registry key), ``serves`` (the set of (kinematics, regime)
   pairs it can solve: ``("finite" | "small", "steady" | "dynamic")``; a pair means the
   radial Scene, a triple (kinematics, regime, geometry) names a lesion-scene geometry,
   ``"axisymmetric"`` or ``"3d"``, see :func:`geometry_of`) and
   ``orders`` (its convergence orders per norm, ``{"max": p, "L2": p, "H1": p}``, each
   a number or a range ``(lo, hi)`` for a rate that lies between two orders over the
   refinements studied; ``{}`` with ``convergence = "exponential"`` for a method
   converging geometrically in N);
2. implement ``_solve(scene, n, level=0, guess=None, **options)`` for a fixed
   resolution: ``n`` base cells (elements, intervals, points per piece) refined
   ``2**level`` times, successive levels nested; ``guess`` is a coarser Solution to
   start from (may be ignored); return a verified
   :class:`~edema_verify.solution.Solution` (steady) or
   :class:`~edema_verify.solution.DynamicSolution` (dynamic), and raise
   :class:`~edema_verify.errors.ConvergenceError` on any failure, never a
   non-converged answer.

It may

3. implement ``_solve_tol(scene, tol, **options)``; the default certifies every
   reported quantity by Richardson on nested levels (:mod:`edema_verify.certify`),
   at the order of :meth:`Backend.richardson_order`; a backend without nested
   levels must implement ``_solve_tol`` itself, attaching ``error_estimate``
   (one relative estimate per quantity of :mod:`edema_verify.quantities`,
   ``relative`` their max);
4. set any of these attributes (the defaults are in the class body):

   ===========================  ==============================================================
   ``convergence``              ``"algebraic"`` or ``"exponential"``
   ``certify_order``            order assumed by ``--tol`` (``dynamic_certify_order`` for dynamics)
   ``dynamic_orders``           per field, ``{"p": {norm: order}, "u": {...}}`` (dynamic backends)
   ``default_n``, ``dynamic_n`` resolution when neither n nor tol is given
   ``tol_n``, ``max_level``     coarsest grid and level cap of the ``--tol`` refinement
   ``extrapolate``              return the Richardson-extrapolated answer when it certifies better
   ``options``                  ``{name: description}`` of every keyword ``_solve``/``_solve_tol`` take
   ``refinement``               ``(n0, levels)`` of its convergence studies (exponential: a list of N)
   ``dynamic_refinement``       the same for dynamic manufactured cases
   ``tolerances``               the ``--tol`` values of its work-precision curves
   ``fixed``                    fixed resolutions drawn as an extra work-precision curve
   ``dynamic_settings``         spatial resolutions of its dynamic work-precision curve
   ``expected_failures``        ``{check name: reason}`` for the conformance kit
   ``dynamic_keeps_times``      ``_solve`` takes ``times`` (output times to store) for dynamic scenes
   ``forcing``                  ``True``: applies ``scene.forcing``; ``False``: declines it (below)
   ``adaptive``                 ``True``: solves to a tolerance only, no ``_solve`` (below)
   ``default_tol``              the tol of ``solve()`` with neither n nor tol (adaptive backends)
   ===========================  ==============================================================

One rule for options: :meth:`Backend.solve` accepts ``n`` or ``tol`` (not both) and
the keywords ``level`` and ``guess`` (fixed resolution), ``times`` (dynamic
``--tol``: the times its estimate covers) and whatever ``options`` declares;
anything else is a :class:`~edema_verify.errors.ValidationError` naming the
option and the ones it takes. Per-call state lives in the call, never on the
instance: the registry caches one instance per backend and sweeps share it
across threads. The suite passes a keyword only where it is stated here, and a
declared one only to a backend whose ``options`` contains exactly that name:

   ===============  ====================================================================
   ``level``        fixed n: the refinement level (convergence studies, ``--tol`` ladders)
   ``guess``        fixed n: the previous (coarser) Solution of a study, to start from
   ``times``        ``--tol`` of a dynamic scene: the times the estimate must cover
   ``rtol``         dynamic ``_solve``: the time integrator's relative tolerance (the
                    default ``_solve_tol`` and the dynamic convergence studies pass it,
                    so a dynamic backend must take it)
   ``time_budget``  ``--tol``, if declared: seconds before the solve gives up with a
                    ConvergenceError (the stiff sweep passes 5 s per case)
   ``start``        ``--tol``, if declared: a nearby Solution to start from (the map
                    passes the neighbouring point's answer)
   ===============  ====================================================================

**Verified at fixed resolution.** ``_solve(scene, n, level)`` returns the discrete
solution on a mesh fixed by ``(n, level)`` alone (never adapted to the answer; level
ℓ + 1 nested in ℓ), with the nonlinear solve converged to rounding, which the
backend checks itself (e.g. Newton's backward error ≤ 1e-10 and a small last step;
solve_bvp's ``status`` is not enough: check the collocation defect). Otherwise it
raises ConvergenceError. The convergence checks fit observed orders to these
answers: an adapted mesh or a loose Newton shows as a wrong order or as "too few
asymptotic refinements".

**Manufactured forcing** (what the convergence checks solve). A scene may carry
``scene.forcing`` (:class:`~edema_verify.scene.Forcing`; ``scene.forced`` says whether it
does; ``scene.terms`` is the forcing or the zero forcing, so residuals need no branch).
A backend with ``forcing = True`` (the default) adds it where the residual convention
of :mod:`edema_verify.scene` puts it (m̂, Ĵ, ĉ from ``physics.fluid_coefficients``,
all 1 in small strain)::

    mass      (R² m̂ p′)′ + R² Ĵ Lp (Y − p) + R² q(R, Lp, t) = R² Ĵ ∂t e   (steady: 0)
    momentum  (R² S_RR)′ − 2R S_ΘΘ − R² ĉ p′ + R² b(R, t) = 0
    R = 1     u = u_outer,  −p′/f′ = Γ (p − p_outer)   (Γ = ∞: p = p_outer)

with ``t = scene.terms``: ``q = t.q(R, Lp, t)`` (Lp the layer's value: at an interface
evaluate q on each side, it may jump with Lp), ``b = t.b(R, t)``, ``t.u_outer``,
``t.p_outer``; dynamic scenes also carry ``t.q_rate`` (∂t q) and ``t.p_initial``
(p(R, 0), None: the consistent uniform state). For instance, small-strain steady
finite volumes on nodes R_i with control volumes V_i (by side of an interface)::

    t = scene.terms
    rhs_i = Y * Lp_i * V_i + t.q(R_i, Lp_i) * V_i          # + flux differences = A p
    robin:  A[N, N] += Γ;  rhs_N += Γ * t.p_outer          # Γ = ∞: p_N = t.p_outer
    M e(R) = p(R) − ∫₀^R t.b + c,  c from u(1) = t.u_outer  # e = (R² u)′ / R²

A backend that ignores the forcing is caught (``manufactured_convergence``: "ignores
scene.forcing"). One that cannot apply it declares ``forcing = False``: it is then
never given a forced scene (:meth:`Backend.check` raises Unsupported), and the
convergence checks measure its declared orders against unforced truths instead, on
one layer (Lp̄ = 1, Γ̄ = 1): the small-strain closed form, spectral at N = 64 in finite
strain, and for dynamics (fig5) the self-convergence of p between levels, its finest
level held to the Laplace-space p(R, t). The manufactured cases remain the stronger
test (they exercise an Lp jump, u_outer, p_outer and a body force); declining them is
for a solver that cannot take a source term at all.

**Adaptive only** (``adaptive = True``). A backend that runs only to a tolerance (as
most solve_bvp scripts do) implements ``_solve_tol`` and no ``_solve``: ``solve(n=…)``
is refused with a ValidationError, ``solve()`` uses ``default_tol``, and the kit's
convergence checks sweep tol (1e-4, 1e-6, 1e-8; ``--full``: every decade) over the same truths
(manufactured, or the unforced ones with ``forcing = False``), requiring in every reported quantity a true
error within the backend's own estimate, an estimate within tol, and an error that
decreases with tol (slope of log error over log tol ≥ 0.5 above rounding); the exact
and property checks hold its estimates to the truth as for any backend.

A minimal complete plug-in (solves the small-strain steady problem by
evaluating the closed form: a "backend" that is exact by construction)::

    from edema_verify.backends.base import Backend
    from edema_verify.exact import ExactSmallStrain
    from edema_verify.solution import Solution
    import numpy as np

    class Exact(Backend):
        name = "exact-demo"
        serves = frozenset({("small", "steady")})
        orders = {}
        convergence = "exponential"

        def _solve(self, scene, n, level=0, guess=None):
            R = np.linspace(0.0, 1.0, n * 2 ** level + 1)
            ex = ExactSmallStrain(scene)
            e = ex.eval(R)
            return Solution(scene=scene, backend=self.name, R=R, u=e["u"], p=e["p"], interpolant=ex.eval)

A Solution is built from nodal values plus any callable ``interpolant(R) ->
{"u", "du", "p", "dp"}`` (e.g. :class:`~edema_verify.solution.LayerSpline` of
nodal values); every derived field, the periphery maxima and the outflow then
come from :mod:`edema_verify.physics`. Register it as
``edema_verify.backends = {"exact-demo" = "pkg.mod:Exact"}`` under
``[project.entry-points]``, or pass ``--backend pkg.mod:Exact``.
"""
from __future__ import annotations

import math

import numpy as np

from edema_verify.errors import Unsupported, ValidationError
from edema_verify.norms import max_abs

__all__ = ["Backend", "Unsupported", "compare_points", "field_differences", "geometry_of", "served"]

COMMON_OPTIONS = ("level", "guess", "times")


def geometry_of(scene) -> str:
    """A scene's geometry: "radial" for the radial Scene, else its ``geometry`` ("axisymmetric", "3d")."""
    return getattr(scene, "geometry", "radial")


def served(entries) -> frozenset:
    """``serves`` as (kinematics, regime, geometry) triples (a pair is radial)."""
    return frozenset(tuple(e) if len(e) == 3 else (e[0], e[1], "radial") for e in entries)


def compare_points(sol) -> np.ndarray:
    """The solution's nodes plus three interior points per cell (catches errors between nodes)."""
    R = np.unique(np.asarray(sol.R, dtype=float))
    a, b = R[:-1], R[1:]
    inner = [a + f * (b - a) for f in (0.25, 0.5, 0.75)]
    return np.sort(np.concatenate([R] + inner))


def field_differences(s1, s2, R) -> dict:
    e1, e2 = s1.eval(R), s2.eval(R)
    return {k: max_abs(e1[k], e2[k]) for k in ("p", "u")}


class Backend:
    """Base class of every backend: see the module docstring for the contract."""
    name = "base"
    serves: frozenset = frozenset()
    orders: dict = {}
    dynamic_orders: dict = {}
    convergence = "algebraic"
    default_n = 100
    dynamic_n = 100
    tol_n = 16
    dynamic_tol_n = 25
    max_level = 12
    dynamic_max_level = 7
    extrapolate = False
    options: dict = {}
    refinement = (20, range(0, 5))
    dynamic_refinement = (10, range(0, 5))
    tolerances = [1e-4, 1e-6, 1e-8]
    fixed: list = []
    dynamic_settings: list = []
    expected_failures: dict = {}
    dynamic_keeps_times = False
    forcing = True
    adaptive = False
    default_tol = 1e-6

    certify_order = None
    dynamic_certify_order = None
    quantity_orders = None      # per-quantity theoretical orders above certify_order (certify.richardson_estimates)

    def richardson_order(self, regime="steady") -> float:
        """The order the ``--tol`` Richardson estimates assume: ``certify_order`` (or
        ``dynamic_certify_order``), else the max-norm (else L²) order declared in ``orders``
        (for dynamic scenes the lowest over the fields of ``dynamic_orders``)."""
        if regime == "dynamic":
            if self.dynamic_certify_order is not None:
                return float(self.dynamic_certify_order)
            o = [v for f in self.dynamic_orders.values() for k, v in f.items() if k in ("max", "L2")]
            return float(min(o)) if o else 2.0
        if self.certify_order is not None:
            return float(self.certify_order)
        return float(self.orders.get("max", self.orders.get("L2", 2.0)))

    def check(self, scene):
        """Raise :class:`Unsupported` unless (kinematics, regime, geometry) is served (and, for
        a backend with ``forcing = False``, the scene carries no manufactured forcing)."""
        if not self.forcing and getattr(scene, "forcing", None) is not None:
            raise Unsupported(f"backend {self.name!r} does not apply manufactured forcing (forcing = False)")
        geo = geometry_of(scene)
        entries = served(self.serves)
        if (scene.kinematics, scene.regime, geo) not in entries:
            what = lambda k, r, g: f"{r} {k}" + ("" if g == "radial" else f" {g}")
            raise Unsupported(f"backend {self.name!r} cannot serve {scene.regime} {scene.kinematics}-strain "
                              f"{'' if geo == 'radial' else geo + ' '}scenes "
                              f"(serves: {', '.join(what(*e) for e in sorted(entries))})")

    def _check_options(self, options, fixed):
        allowed = set(self.options) | ({"level", "guess"} if fixed else set()) | {"times"}
        bad = sorted(set(options) - allowed)
        if bad:
            raise ValidationError(f"backend {self.name!r} does not take option {bad[0]!r}; it takes: "
                                  f"{', '.join(sorted(allowed)) or 'none'}")

    def solve(self, scene, n=None, tol=None, **options):
        """Solve ``scene`` at a fixed resolution or to an accuracy.

        Parameters
        ----------
        scene : Scene
        n : int, optional
            Base resolution (default ``default_n``/``dynamic_n``); ``level=ℓ`` refines 2^ℓ times.
            Refused by an adaptive backend.
        tol : float, optional
            Target relative accuracy of every reported quantity (not with ``n``; an adaptive
            backend's default is ``default_tol``).
        **options
            ``level``, ``guess`` (fixed n), ``times`` (dynamic tol) and the declared ``options``.

        Returns
        -------
        Solution or DynamicSolution
            Verified; with ``tol``, ``error_estimate`` certifies every quantity.

        Raises
        ------
        Unsupported, ValidationError, ConvergenceError

        >>> from edema_verify.api import get_backend
        >>> from edema_verify.scene import named_scene
        >>> fd = get_backend("fd")
        >>> sol = fd.solve(named_scene("fig3", kinematics="small"), tol=1e-6)
        >>> sol.error_estimate["relative"] <= 1e-6, sol.error_estimate["method"].split(" (")[0]
        (True, 'richardson-extrapolated')
        >>> fd.solve(named_scene("fig3"), n=10, rtol=1e-3, not_an_option=1)
        Traceback (most recent call last):
        ...
        edema_verify.errors.ValidationError: backend 'fd' does not take option 'not_an_option'; it takes: ftol, graded, guess, level, maxiter, rtol, times, xtol
        """
        self.check(scene)
        if n is not None and tol is not None:
            raise ValidationError("give n or tol, not both")
        if self.adaptive:
            if n is not None:
                raise ValidationError(f"backend {self.name!r} is adaptive only: give tol, not n")
            tol = self.default_tol if tol is None else tol
        self._check_options(options, fixed=tol is None)
        if tol is not None:
            if not (isinstance(tol, (int, float, np.floating)) and tol > 0 and math.isfinite(tol)):
                raise ValidationError(f"tol must be finite and > 0, got {tol}")
            return self._solve_tol(scene, float(tol), **options)
        times = options.pop("times", None)
        if times is not None and scene.regime == "dynamic" and self.dynamic_keeps_times:
            options["times"] = np.asarray(times, dtype=float)
        n = (self.dynamic_n if scene.regime == "dynamic" else self.default_n) if n is None else n
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ValidationError(f"n must be an integer >= 1, got {n!r}")
        level = options.get("level", 0)
        if not (isinstance(level, (int, np.integer)) and 0 <= level <= 30):
            raise ValidationError(f"level must be an integer in [0, 30], got {level!r}")
        return self._solve(scene, int(n), **options)

    def _solve(self, scene, n, level=0, guess=None, **options):
        raise NotImplementedError

    def _solve_tol(self, scene, tol, times=None, **options):
        from edema_verify.certify import certify_dynamic, certify_steady
        if scene.regime == "dynamic":
            t = np.linspace(0.0, scene.t_end, 11)[1:] if times is None else np.asarray(times, dtype=float)
            keep = {"times": t} if self.dynamic_keeps_times else {}
            return certify_dynamic(self, scene, tol,
                                   lambda n, level, rtol: self._solve(scene, n, level=level, rtol=rtol, **keep,
                                                                      **options),
                                   n0=self.dynamic_tol_n, order=self.richardson_order("dynamic"), times=t,
                                   max_level=self.dynamic_max_level)
        return certify_steady(self, scene, tol,
                              lambda n, level, guess: self._solve(scene, n, level=level, guess=guess, **options),
                              n0=self.tol_n, order=self.richardson_order(), extrapolate=self.extrapolate,
                              max_level=self.max_level, quantity_orders=self.quantity_orders)
