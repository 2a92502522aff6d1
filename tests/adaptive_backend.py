"""An adaptive-only plug-in written from the backend contract alone (backends/base.py):
``scipy.integrate.solve_bvp`` run to a residual tolerance, as most users' scripts run it,
with no fixed-resolution solve. It declares ``adaptive = True`` and certifies its own
answers (the conformance kit then grades it by tolerance sweeps), applies the
manufactured forcing (``scene.terms``) and takes the ``time_budget`` option the stiff
sweep passes.

Per layer, mapped to s ∈ [0, 1] and stacked, y = [e = u/R, σ = S_RR, p, z = m̂ p′] solve
the residual convention of edema_verify/scene.py as a first-order system:

    e′ = (u′ − e)/R,   σ′ = −2(σ − S_ΘΘ)/R + ĉ p′ − b,   p′ = z/m̂,   z′ = −2z/R − Ĵ Lp (Y − p) − q

with u′ from (e, σ) (physics.radial_strain_from_stress). At R = 0: σ = S_RR(e, e), z = 0
(−2z/R is solve_bvp's singular term); every variable is continuous at an interface;
at R = 1: e = u_outer and z + ĉ Γ (p − p_outer) = 0 (Γ = ∞: p = p_outer).

The estimate: the adapted answer is re-solved on its bisected mesh without adaptation
(Newton checked through the collocation defect); collocation is order 4, so the error
of the adapted answer is 16/15 of the difference in each reported quantity, times a
safety factor. The residual tolerance is tightened until the estimate meets tol.
"""
import math
import time

import numpy as np

from edema_verify import physics
from edema_verify.backends.base import Backend
from edema_verify.errors import ConvergenceError, ValidationError
from edema_verify.quantities import estimate_record, probe, relative_differences, steady_quantities, worst
from edema_verify.solution import Solution, layer_index

MAX_NODES = 200_000


class _OutOfTime(Exception):
    pass


class _System:
    """The stacked first-order system of one scene, in variables scaled by the load."""

    def __init__(self, scene, deadline, robin=1.0):
        self.scene, self.deadline, self.robin = scene, deadline, robin
        self.layers = scene.layers
        t = scene.terms
        sp = max(abs(scene.Y), abs(t.p_outer), 1e-300)
        se = max(min(sp / scene.M, 1.0), abs(t.u_outer), 1e-300)
        self.D = np.tile([se, scene.M * se, sp, sp], len(self.layers))[:, None]
        n = 4 * len(self.layers)
        self.S = np.zeros((n, n))
        self.S[3, 3] = -2.0

    def _rhs(self, R, y, Lp):
        sc, t = self.scene, self.scene.terms
        e, sig, p, z = y
        er = physics.radial_strain_from_stress(e, sig, sc.lam, sc.mu, sc.kinematics)
        _, Stt = physics.stresses(er, e, sc.lam, sc.mu, sc.kinematics)
        m, J, c = physics.fluid_coefficients(er, e, sc.kinematics)
        safe = np.where(R > 0, R, 1.0)
        dp = z / m
        de = np.where(R > 0, (er - e) / safe, 0.0)
        dsig = np.where(R > 0, -2.0 * (sig - Stt) / safe, 0.0) + c * dp - t.b(R)
        dz = -J * Lp * (sc.Y - p) - t.q(R, Lp)
        return de, dsig, dp, dz, safe

    def fun(self, s, yt):
        if time.perf_counter() > self.deadline:
            raise _OutOfTime()
        y = self.D * yt
        out = np.empty_like(y)
        for i, (a, c, Lp) in enumerate(self.layers):
            w = c - a
            R = a + w * s
            de, dsig, dp, dz, safe = self._rhs(R, y[4 * i:4 * i + 4], Lp)
            if i > 0:                                    # layer 0: −2z/R is the singular term S
                dz = dz - 2.0 * y[4 * i + 3] / safe
            out[4 * i:4 * i + 4] = w * np.array([de, dsig, dp, dz])
        return out / self.D

    def bc(self, yat, ybt):
        sc, t = self.scene, self.scene.terms
        ya, yb = self.D[:, 0] * yat, self.D[:, 0] * ybt
        e0, sig0 = ya[0], ya[1]
        Srr0, _ = physics.stresses(e0, e0, sc.lam, sc.mu, sc.kinematics)
        res = [(sig0 - Srr0) / self.D[1, 0], ya[3] / self.D[3, 0]]
        for i in range(len(self.layers) - 1):
            res += list((yb[4 * i:4 * i + 4] - ya[4 * i + 4:4 * i + 8]) / self.D[4 * i:4 * i + 4, 0])
        e1, sig1, p1, z1 = yb[-4:]
        res.append((e1 - t.u_outer) / self.D[0, 0])
        if math.isinf(sc.gamma):
            res.append((p1 - t.p_outer) / self.D[2, 0])
        else:
            er1 = physics.radial_strain_from_stress(e1, sig1, sc.lam, sc.mu, sc.kinematics)
            _, _, c1 = physics.fluid_coefficients(er1, e1, sc.kinematics)
            res.append((z1 + self.robin * c1 * sc.gamma * (p1 - t.p_outer)) / self.D[3, 0])
        return np.array(res)

    def defect(self, r):
        """Largest relative collocation defect at the interval midpoints (0 for a converged Newton)."""
        xm = 0.5 * (r.x[:-1] + r.x[1:])
        f = self.fun(xm, r.sol(xm)) + self.S @ r.sol(xm) / xm
        return float(np.max(np.abs(r.sol(xm, 1) - f) / (1.0 + np.abs(f))))


class AdaptiveBVP(Backend):
    """solve_bvp to a tolerance, finite and small strain, steady; adaptive only."""
    name = "adaptive-bvp"
    serves = frozenset({("finite", "steady"), ("small", "steady")})
    adaptive = True
    default_tol = 1e-6
    time_budget = 20.0
    options = {"time_budget": "seconds before a solve gives up and fails loudly (default 20)"}
    safety = 1.5
    robin = 1.0          # the sign of the outflow term (a broken copy flips it)

    def _bvp(self, system, x, y, tol, max_nodes):
        from scipy.integrate import solve_bvp
        with np.errstate(all="ignore"):
            return solve_bvp(system.fun, system.bc, x, y, S=system.S, tol=tol, bc_tol=max(1e-13, tol * 1e-2),
                             max_nodes=max_nodes)

    def _adapted(self, scene, tol, deadline, start=None):
        """solve_bvp at residual tolerance ``tol``: warm from ``start``, else from zero on 11 nodes,
        else by load continuation (Ȳ and the forcing scaled by θ = 1/4, 1/2, 3/4, 1)."""
        system = _System(scene, deadline, self.robin)
        if start is not None:
            r = self._bvp(system, start.x, start.y, tol, MAX_NODES)
            if r.status == 0:
                return system, r
        x = np.linspace(0.0, 1.0, 11)
        y = np.zeros((system.S.shape[0], x.size))
        r = self._bvp(system, x, y, tol, MAX_NODES)
        if r.status == 0:
            return system, r
        for theta in (0.25, 0.5, 0.75, 1.0):
            step = _System(scene.loaded(theta), deadline, self.robin)
            step.D = system.D
            r = self._bvp(step, x, y, tol if theta == 1.0 else max(tol, 1e-6), MAX_NODES)
            if r.status != 0:
                raise ConvergenceError(f"adaptive-bvp: solve_bvp status {r.status} at load {theta:g}: {r.message}")
            x, y = r.x, r.y
        return system, r

    def _bisected(self, system, r):
        """The adapted answer re-solved on its bisected mesh, no adaptation; Newton checked."""
        xb = np.sort(np.concatenate([r.x, 0.5 * (r.x[:-1] + r.x[1:])]))
        rb = self._bvp(system, xb, r.sol(xb), 1e-10, xb.size)
        if rb.status == 2 or rb.x.size != xb.size or system.defect(rb) > 1e-8:
            raise ConvergenceError("adaptive-bvp: the Newton solve on the bisected mesh did not converge")
        return rb

    def _answer(self, scene, system, r):
        layers, D = system.layers, system.D

        def interp(R):
            R = np.asarray(R, dtype=float)
            flat = R.ravel()
            idx = layer_index(scene, flat)
            out = {k: np.empty_like(flat) for k in ("u", "du", "p", "dp")}
            for i, (a, c, _) in enumerate(layers):
                sel = idx == i
                if np.any(sel):
                    e, sig, p, z = (D * r.sol((flat[sel] - a) / (c - a)))[4 * i:4 * i + 4]
                    er = physics.radial_strain_from_stress(e, sig, scene.lam, scene.mu, scene.kinematics)
                    m, _, _ = physics.fluid_coefficients(er, e, scene.kinematics)
                    out["u"][sel], out["du"][sel], out["p"][sel], out["dp"][sel] = flat[sel] * e, er, p, z / m
            return {k: v.reshape(R.shape) for k, v in out.items()}

        nodes = np.unique(np.concatenate([a + (c - a) * r.x for a, c, _ in layers]))
        e = interp(nodes)
        return Solution(scene=scene, backend=self.name, R=nodes, u=e["u"], p=e["p"], interpolant=interp,
                        message=r.message, iterations=int(r.niter), backward_error=float(np.max(r.rms_residuals)),
                        resolution={"nodes": int(r.x.size), "adaptive": True})

    def estimate(self, answer, check):
        """Relative error per reported quantity of ``answer``, from the bisected-mesh answer."""
        P = probe(answer)
        d = relative_differences(steady_quantities(answer, P), steady_quantities(check, P))
        return {k: self.safety * 16.0 / 15.0 * v for k, v in d.items()}

    def _solve_tol(self, scene, tol, time_budget=None, times=None):
        budget = self.time_budget if time_budget is None else time_budget
        if not (isinstance(budget, (int, float)) and budget > 0):
            raise ValidationError(f"time_budget must be a number of seconds > 0, got {time_budget!r}")
        t0 = time.perf_counter()
        deadline = t0 + budget
        bvp_tol, r, history = min(1e-3, tol), None, []
        try:
            for _ in range(10):
                system, r = self._adapted(scene, bvp_tol, deadline, start=r)
                answer = self._answer(scene, system, r)
                est = self.estimate(answer, self._answer(scene, system, self._bisected(system, r)))
                history.append({"bvp_tol": bvp_tol, "nodes": int(r.x.size), "estimate": worst(est)})
                if worst(est) <= tol:
                    answer.solve_time = time.perf_counter() - t0
                    answer.error_estimate = estimate_record(est, "bisected mesh (order 4)", history=history)
                    return answer
                bvp_tol = max(1e-13, bvp_tol * max(0.01, min(0.5, 0.5 * tol / worst(est))))
        except _OutOfTime:
            raise ConvergenceError(f"adaptive-bvp: time budget of {budget:g} s exhausted") from None
        raise ConvergenceError(f"adaptive-bvp: tolerance {tol:g} not met (last estimate {worst(est):.2e})")
