"""Collocation backend: ``scipy.integrate.solve_bvp`` (cubic C¹ spline collocated at
midpoints, i.e. 3-stage Lobatto IIIA, order 4), multipoint across every Lp jump.

Variables on each layer, for both kinematics, are ``y = [et, σ, p, z]``:

* ``et = u/R = f/R − 1``: regular at R = 0 (f is odd), with no lost digits for
  tiny strains (``f/R`` itself would lose them);
* ``σ = S_RR``: continuous across interfaces, and f′ follows from (et, σ) in
  closed form (:func:`physics.radial_strain_from_stress`);
* ``p``, and the flux ``z = m̂ p′`` (Lagrangian flux / R²), continuous across
  interfaces and O(R) at the centre.

    et′ = (er − et)/R,   σ′ = −2(σ − S_ΘΘ)/R + ĉ z/m̂ − b,   p′ = z/m̂,
    z′ = −2z/R − Ĵ Lp (Y − p) − q.

Each layer is mapped to s ∈ [0, 1] and the layers are stacked. The centre's
−2z/R is solve_bvp's singular term S (so z(0) = 0); the other 1/R terms vanish
like R there and take their limit 0 at R = 0. Conditions: σ(0) = S_RR(et₀, et₀)
(f′(0) = f/R), z(0) = 0; all four variables continuous at each interface;
et(1) = u_outer and z(1) + ĉ Γ (p − p_outer) = 0 (Γ = ∞: p(1) = p_outer).

``--tol`` drives solve_bvp's tol (bc_tol = tol/100); the error of the adapted
solution in every reported quantity is then estimated by re-solving on the
bisected mesh without adaptation (order 4: err ≈ 16/15 · difference) and tol is
re-aimed until the estimate meets the target. The bisected solve is a Newton on
the same collocation equations warm-started from the adapted answer (one or two
steps; converged to a step ≤ 1e-12, then the collocation defect and boundary
residual are checked as for any fixed mesh), its Jacobian factorised as a banded
matrix in physical order (LAPACK gbtrf) instead of SuperLU on solve_bvp's stacked
layers. ``--n`` fixes the mesh (n intervals
per layer). Both Jacobians are exact: ``fun_jac`` analytic (chain rule through
the physics core's derivatives), ``bc_jac`` by complex step; solve_bvp's default
forward differences cost 4·(layers) extra evaluations per Jacobian and limit the
reachable accuracy.
"""
from __future__ import annotations

import math
import time

import numpy as np

from edema_verify import physics
from edema_verify.grids import layer_grid
from edema_verify.errors import ConvergenceError, ValidationError
from edema_verify.solution import Solution, layer_index

from .base import Backend

__all__ = ["CollocationBackend"]


class _OutOfTime(Exception):
    """Raised from inside solve_bvp's callbacks when the call's time budget is spent."""


class _Problem:
    """The stacked multipoint system in variables scaled by their magnitude in the
    small-strain solution (solve_bvp's tolerance is on r/(1 + |f|), so unscaled tiny
    fields would only be resolved in an absolute sense)."""

    def __init__(self, scene, scale=None):
        self.s = scene
        self.L = scene.layers
        self.nl = len(self.L)
        S = np.zeros((4 * self.nl, 4 * self.nl))
        S[3, 3] = -2.0
        self.S = S
        lay = np.array(self.L, dtype=float).reshape(-1, 3)
        self._A, self._W, self._Lp = lay[:, :1], lay[:, 1:2] - lay[:, :1], lay[:, 2:3]     # (nl, 1) each
        self._core = (np.arange(self.nl) == 0)[:, None]
        if scale is None:
            scale = np.ones(4)
            if not scene.forced:
                g = self._physical_guess(np.linspace(0.0, 1.0, 201))
                m = np.max(np.abs(g.reshape(self.nl, 4, -1)), axis=(0, 2))
                scale = np.where(m > 0, m, 1.0)
        self.scale = np.asarray(scale, dtype=float)
        self.sc = np.tile(self.scale, self.nl)[:, None]

    def unscale(self, Yh):
        return np.asarray(Yh) * (self.sc if np.ndim(Yh) == 2 else self.sc[:, 0])

    def rhs(self, R, y, Lp, core):
        s = self.s
        kin = s.kinematics
        et, sig, p, z = y
        er = physics.radial_strain_from_stress(et, sig, s.lam, s.mu, kin)
        m, J, c = physics.fluid_coefficients(er, et, kin)
        _, Stt = physics.stresses(er, et, s.lam, s.mu, kin)
        pos = R > 0
        inv = np.where(pos, 1.0 / np.where(pos, R, 1.0), 0.0)
        dp = z / m
        d_et = (er - et) * inv
        d_sig = -2.0 * (sig - Stt) * inv + c * dp
        d_z = -J * Lp * (s.Y - p)
        if s.forced:
            d_sig = d_sig - s.terms.b(R)
            d_z = d_z - s.terms.q(R, Lp)
        if isinstance(core, np.ndarray):          # layers stacked along axis 0: core marks the centre layer
            d_z = d_z - 2.0 * z * inv * ~core
        elif not core:
            d_z = d_z - 2.0 * z * inv
        return np.array([d_et, d_sig, dp, d_z])

    def rhs_jacobian(self, R, y, Lp, core):
        """∂rhs/∂y, shape (4, 4, m): er = er(et, σ) is implicit in S_RR(er, et) = σ, so
        ∂er/∂σ = 1/∂_er S_RR and ∂er/∂et = −∂_et S_RR/∂_er S_RR; the rest is the chain rule
        through physics' stress and fluid derivatives."""
        s = self.s
        kin = s.kinematics
        et, sig, p, z = y
        er = physics.radial_strain_from_stress(et, sig, s.lam, s.mu, kin)
        a_r, a_t, b_r, b_t = physics.stress_derivatives(er, et, s.lam, s.mu, kin)
        m, J, c = physics.fluid_coefficients(er, et, kin)
        (m_r, m_t), (J_r, J_t), (c_r, c_t) = physics.fluid_derivatives(er, et, kin)
        r_s = 1.0 / a_r
        r_e = -a_t * r_s
        tot = lambda g_r, g_t: (g_r * r_e + g_t, g_r * r_s)        # d/d(et, σ) of g(er, et)
        Stt_e, Stt_s = tot(b_r, b_t)
        m_e, m_s = tot(m_r, m_t)
        J_e, J_s = tot(J_r, J_t)
        c_e, c_s = tot(c_r, c_t)
        pos = R > 0
        inv = np.where(pos, 1.0 / np.where(pos, R, 1.0), 0.0)
        zero = np.zeros_like(R) + 0.0 * et
        jac = np.zeros((4, 4) + np.shape(zero))
        jac[0, 0], jac[0, 1] = (r_e - 1.0) * inv, r_s * inv
        jac[1, 0] = 2.0 * Stt_e * inv + z * (c_e * m - c * m_e) / (m * m)
        jac[1, 1] = -2.0 * (1.0 - Stt_s) * inv + z * (c_s * m - c * m_s) / (m * m)
        jac[1, 3] = c / m
        jac[2, 0], jac[2, 1], jac[2, 3] = -z * m_e / (m * m), -z * m_s / (m * m), 1.0 / m
        L = Lp * (s.Y - p)
        jac[3, 0], jac[3, 1], jac[3, 2] = -L * J_e, -L * J_s, J * Lp
        if isinstance(core, np.ndarray):
            jac[3, 3] = np.where(core, 0.0, -2.0 * inv)
        elif not core:
            jac[3, 3] = -2.0 * inv
        return jac

    deadline = math.inf          # set per call: solve_bvp is interrupted from inside when it passes

    def fun(self, x, Yh):
        if time.perf_counter() > self.deadline:
            raise _OutOfTime()
        Y = Yh * self.sc
        if not self.s.forced:                     # every layer in one evaluation (rows: layer, columns: x)
            m = np.size(x)
            d = self.rhs(self._A + self._W * x, Y.reshape(self.nl, 4, m).transpose(1, 0, 2), self._Lp, self._core)
            return (self._W * d).transpose(1, 0, 2).reshape(4 * self.nl, m) / self.sc
        out = np.empty_like(Y)
        for i, (a, c, Lp) in enumerate(self.L):
            w = c - a
            out[4 * i:4 * i + 4] = w * self.rhs(a + w * x, Y[4 * i:4 * i + 4], Lp, core=(i == 0))
        return out / self.sc

    def fun_jac(self, x, Yh):
        """∂fun/∂Yh, shape (n, n, m): block diagonal over layers, in the scaled variables."""
        Y = Yh * self.sc
        n = Y.shape[0]
        out = np.zeros((n, n, x.size))
        sc = self.scale
        if not self.s.forced:
            m = np.size(x)
            blk = self._W * self.rhs_jacobian(self._A + self._W * x, Y.reshape(self.nl, 4, m).transpose(1, 0, 2),
                                              self._Lp, self._core)               # (4, 4, nl, m)
            blk = blk * (sc[None, :, None, None] / sc[:, None, None, None])
            for i in range(self.nl):
                out[4 * i:4 * i + 4, 4 * i:4 * i + 4] = blk[:, :, i]
            return out
        for i, (a, c, Lp) in enumerate(self.L):
            w = c - a
            blk = w * self.rhs_jacobian(a + w * x, Y[4 * i:4 * i + 4], Lp, core=(i == 0))
            out[4 * i:4 * i + 4, 4 * i:4 * i + 4] = blk * (sc[None, :, None] / sc[:, None, None])
        return out

    def bc_jac(self, ya_h, yb_h):
        """(∂bc/∂ya, ∂bc/∂yb) in the scaled variables, by complex step (exact to rounding)."""
        n = ya_h.size
        h = 1e-200
        # all 2n perturbations at once: column j perturbs ya[j] (j < n) or yb[j − n]
        a = np.repeat(ya_h.astype(complex)[:, None], 2 * n, axis=1)
        b = np.repeat(yb_h.astype(complex)[:, None], 2 * n, axis=1)
        idx = np.arange(n)
        a[idx, idx] += 1j * h
        b[idx, n + idx] += 1j * h
        Jm = self._bc(a, b).imag / h
        return Jm[:, :n].copy(), Jm[:, n:].copy()

    def bc(self, ya_h, yb_h):
        return np.real(self._bc(ya_h, yb_h)).astype(float)

    def _bc(self, ya_h, yb_h):
        two = np.ndim(ya_h) == 2              # columns of states at once (bc_jac)
        sc, scale = (self.sc, self.scale[:, None]) if two else (self.sc[:, 0], self.scale)
        ya, yb = ya_h * sc, yb_h * sc
        ets, sigs, ps, zs = self.scale
        s = self.s
        kin = s.kinematics
        et0, sig0 = ya[0], ya[1]
        Srr0, _ = physics.stresses(et0, et0, s.lam, s.mu, kin)
        res = [(sig0 - Srr0) / sigs, ya[3] / zs]
        for i in range(1, self.nl):
            res.extend((ya[4 * i:4 * i + 4] - yb[4 * (i - 1):4 * i]) / scale)
        et1, p1, z1 = yb[-4], yb[-2], yb[-1]
        fo = s.terms
        res.append((et1 - fo.u_outer) / ets)
        G = s.gamma
        if math.isinf(G):
            res.append((p1 - fo.p_outer) / ps)
        else:
            er1 = physics.radial_strain_from_stress(et1, yb[-3], s.lam, s.mu, kin)
            _, _, c1 = physics.fluid_coefficients(er1, et1, kin)
            res.append((z1 + c1 * G * (p1 - fo.p_outer)) / (zs + G * ps))
        return np.array(res)

    def guess(self, x):
        """Scaled initial guess: the closed-form small-strain solution (zeros if forced)."""
        return self._physical_guess(x) / self.sc

    def _physical_guess(self, x):
        Y = np.zeros((4 * self.nl, x.size))
        if self.s.forced:
            return Y
        from edema_verify.exact import ExactSmallStrain
        ex = self.__dict__.get("_exact")
        if ex is None:                            # a guess: float64 will do (built once per problem)
            ex = self._exact = ExactSmallStrain(self.s.replace(kinematics="small"), dtype=np.float64)
        for i, (a, c, Lp) in enumerate(self.L):
            R = a + (c - a) * x
            Y[4 * i:4 * i + 4] = _to_state(ex.eval(R), R, self.s, "small")
        return Y

    def collocation_defect(self, sol):
        """max |y′ − f(x, y)| / (1 + |f|) at the midpoints: zero when the collocation
        equations hold (the check that a fixed-mesh solve really converged)."""
        x = sol.x
        xm = 0.5 * (x[:-1] + x[1:])
        f = self.fun(xm, sol.sol(xm)) + self.S @ sol.sol(xm) / xm
        return float(np.max(np.abs(sol.sol(xm, 1) - f) / (1.0 + np.abs(f))))


class CollocationBackend(Backend):
    """scipy's solve_bvp (order 4), multipoint across every Lp jump, exact Jacobians."""
    name = "collocation"
    serves = frozenset({("finite", "steady"), ("small", "steady")})
    orders = {"max": 4.0}
    default_n = 64
    tol_n = 8
    max_nodes = 200_000
    direct_nodes = 5_000
    time_budget = 30.0   # seconds per solve: a hard case fails loudly instead of grinding
    options = {"time_budget": "seconds before a solve gives up and fails loudly (default 30)"}
    refinement = (4, range(0, 5))
    tolerances = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]

    def _deadline(self, time_budget):
        budget = self.time_budget if time_budget is None else float(time_budget)
        if not (budget > 0):
            raise ValidationError(f"time_budget must be > 0 seconds, got {time_budget!r}")
        return budget, time.perf_counter() + budget

    def _bvp(self, prob, x, y0, tol, max_nodes):
        from scipy.integrate import solve_bvp
        with np.errstate(all="ignore"):
            return solve_bvp(prob.fun, prob.bc, x, y0, S=prob.S, fun_jac=prob.fun_jac, bc_jac=prob.bc_jac,
                             tol=tol, bc_tol=min(tol * 1e-2, 1e-6), max_nodes=max_nodes)

    def _run(self, prob, x, y0, tol, max_nodes, fixed, clock):
        budget, deadline = clock
        prob.deadline = deadline
        try:
            if time.perf_counter() > deadline:
                raise _OutOfTime()
            r = self._bvp(prob, x, y0, tol, max_nodes)
        except _OutOfTime:
            raise ConvergenceError(f"collocation: the time budget of {budget:g} s is exhausted "
                                   f"(solve_bvp at tol {tol:.1e} from {np.size(x)} nodes)") from None
        if fixed:
            defect = prob.collocation_defect(r) if r.status != 2 else math.inf
            bcres = float(np.max(np.abs(prob.bc(r.sol(0.0), r.sol(1.0)))))
            if r.status == 2 or not (defect < 1e-8 and bcres < 1e-10):
                raise ConvergenceError(f"collocation: fixed-mesh Newton did not converge "
                                       f"(collocation defect {defect:.2e}, bc residual {bcres:.2e})")
        elif r.status != 0:
            raise ConvergenceError(f"collocation: solve_bvp status {r.status}: {r.message} "
                                   f"(max rms residual {np.max(r.rms_residuals):.2e}, nodes {r.x.size})")
        return prob, r

    def _fixed_newton(self, prob, x, y0h, clock, maxiter=6):
        """The collocation equations of solve_bvp (the same Lobatto IIIA residual and global
        Jacobian, scipy's own functions) on the fixed mesh ``x`` by Newton from the scaled
        guess ``y0h``, without solve_bvp's mesh control and residual estimation (a warm start
        near the discrete solution converges in one or two steps). Converged when the full
        step is ≤ 1e-12 (1 + max|y|) in the scaled variables; a Jacobian is reused for the
        simplified correction at the new iterate (as edema_verify.newton does). Returns a
        result with solve_bvp's fields (x, y, sol, niter, status, message, rms_residuals);
        raises ConvergenceError if it does not converge (it checks the collocation defect and
        the boundary residual as for any fixed-mesh solve), _OutOfTime past the deadline."""
        from types import SimpleNamespace
        n, m = y0h.shape
        S = prob.S
        pinv = np.linalg.pinv
        Bm = np.identity(n) - pinv(S) @ S
        D = pinv(np.identity(n) - S)
        h = np.diff(x)
        p = np.empty(0)
        try:                                     # scipy's private solve_bvp internals (scipy >= 1.11)
            from scipy.integrate import _bvp
            _bvp.collocation_fun, _bvp.create_spline                      # used below: present in this scipy
            fun, bc, fjac, bjac = _bvp.wrap_functions(prob.fun, prob.bc, prob.fun_jac, prob.bc_jac, 0, x[0], S, D,
                                                      float)
            col_fun, factor = _system(n, m, fun, bc, fjac, bjac, x, h, prob.nl)
        except (ImportError, AttributeError, TypeError) as exc:   # another scipy: the caller re-solves instead
            raise ConvergenceError(f"collocation: this scipy's solve_bvp internals differ ({exc}); "
                                   "the certificate re-solves with solve_bvp") from None
        y = np.array(y0h, dtype=float)
        y[:, 0] = Bm @ y[:, 0]
        prob.deadline = clock[1]

        def residual(y):
            col_res, y_mid, f, f_mid = col_fun(y, p)
            bc_res = bc(y[:, 0], y[:, -1], p)
            return np.hstack((col_res.ravel(order="F"), bc_res)), (y_mid, f, f_mid, bc_res)

        try:
            with np.errstate(all="ignore"):
                res, parts = residual(y)
                lu, it, step = None, 0, math.inf
                for it in range(1, maxiter + 1):
                    if lu is None:
                        lu = factor(y, p, *parts)
                    dy = lu.solve(res)[:m * n].reshape((n, m), order="F")
                    if not np.all(np.isfinite(dy)):
                        raise ConvergenceError("collocation: fixed-mesh Newton: non-finite step")
                    step = float(np.max(np.abs(dy))) / (1.0 + float(np.max(np.abs(y))))
                    y = y - dy
                    y[:, 0] = Bm @ y[:, 0]
                    res, parts = residual(y)
                    if step <= 1e-12:
                        break
                    if step > 1e-6:
                        lu = None                # far from the solution: a fresh Jacobian
                else:
                    raise ConvergenceError(f"collocation: fixed-mesh Newton did not converge in {maxiter} steps "
                                           f"(last step {step:.1e})")
        except np.linalg.LinAlgError as exc:     # singular Jacobian
            raise ConvergenceError(f"collocation: fixed-mesh Newton: {exc}") from None
        f = parts[1]
        r = SimpleNamespace(x=x, y=y, sol=_bvp.create_spline(y, f, x, h), niter=it, status=1,
                            message="fixed-mesh Newton converged", step=step)
        defect = prob.collocation_defect(r)
        bcres = float(np.max(np.abs(prob.bc(y[:, 0], y[:, -1]))))
        if not (defect < 1e-8 and bcres < 1e-10):
            raise ConvergenceError(f"collocation: fixed-mesh Newton did not converge "
                                   f"(collocation defect {defect:.2e}, bc residual {bcres:.2e})")
        r.rms_residuals = np.array([defect])
        return r

    def _solve_robust(self, scene, x, tol, max_nodes, fixed, clock, y0=None):
        """Direct solve from the small-strain guess; on failure, load continuation at a
        loose tolerance, each step's guess resampled on the coarse graded initial mesh
        (passing a step's adapted mesh on multiplies nodes), then the full-load solve at
        the target tolerance. Fixed-mesh solves keep their mesh."""
        prob = _Problem(scene)
        y0 = prob.guess(x) if y0 is None else y0 / prob.sc
        try:
            return self._run(prob, x, y0, tol, min(max_nodes, self._cap(tol)), fixed, clock) + (None,)
        except ConvergenceError as exc:
            first = exc
        if scene.kinematics == "small" and not scene.forced:
            raise first
        theta, step, prev, thetas = 0.0, 0.25, None, []
        while theta < 1.0:
            t = min(1.0, theta + step)
            xg = x if (fixed or prev is None) else self.initial_mesh(scene)
            g = prob.guess(xg) * t if prev is None else prev.sol(xg) * (t / theta)
            final = t == 1.0
            try:
                _, r = self._run(_Problem(scene.loaded(t), prob.scale), xg, g,
                                 tol if (final or fixed) else max(tol, 1e-5),
                                 max_nodes if final else self._cap(1e-5), fixed, clock)
            except ConvergenceError as exc:
                if "time budget" in str(exc):
                    raise
                step /= 2
                if step < 1.0 / 256:
                    raise ConvergenceError(f"{first}; continuation stalled at load {theta:.3g}") from None
                continue
            theta, prev = t, r
            thetas.append(t)
            step = min(1.0, 1.5 * step)
        return prob, prev, thetas

    def _cap(self, tol):
        """Node cap for exploratory solves: a diverging solve_bvp multiplies nodes, a
        converging one needs about tol^(-1/4) of them."""
        return max(self.direct_nodes, int(50 * tol ** -0.25))

    def initial_mesh(self, scene):
        """Common s-mesh: the union of every layer's graded grid mapped to [0, 1]."""
        R = layer_grid(scene, self.tol_n * 5)
        parts = [(R[(R >= a) & (R <= c)] - a) / (c - a) for a, c, _ in scene.layers]
        return np.unique(np.round(np.concatenate(parts + [np.array([0.0, 1.0])]), 15))

    def _solution(self, scene, prob, r, t_setup, t_solve, resolution, diag):
        L = prob.L

        def interp(R):
            R = np.asarray(R, dtype=float)
            flat = R.ravel()
            idx = layer_index(scene, flat)
            out = {k: np.empty_like(flat) for k in ("u", "du", "p", "dp")}
            for i, (a, c, Lp) in enumerate(L):
                sel = idx == i
                if not np.any(sel):
                    continue
                Ri = flat[sel]
                et, sig, p, z = prob.unscale(r.sol((Ri - a) / (c - a)))[4 * i:4 * i + 4]
                er = physics.radial_strain_from_stress(et, sig, scene.lam, scene.mu, scene.kinematics)
                m, _, _ = physics.fluid_coefficients(er, et, scene.kinematics)
                out["u"][sel], out["du"][sel], out["p"][sel], out["dp"][sel] = Ri * et, er, p, z / m
            return {k: v.reshape(R.shape) for k, v in out.items()}

        nodes = np.unique(np.concatenate([a + (c - a) * r.x for a, c, _ in L]))
        e = interp(nodes)
        return Solution(scene=scene, backend=self.name, R=nodes, u=e["u"], p=e["p"], interpolant=interp,
                        message=r.message, iterations=int(r.niter),
                        backward_error=float(np.max(r.rms_residuals)), resolution=resolution,
                        setup_time=t_setup, solve_time=t_solve,
                        diagnostics={"status": int(r.status), "max_rms_residual": float(np.max(r.rms_residuals)),
                                     **diag})

    def _solve(self, scene, n, level=0, guess=None, time_budget=None):
        """Fixed mesh: n·2^level intervals per layer, uniform in s (nested across levels)."""
        clock = self._deadline(time_budget)
        t0 = time.perf_counter()
        m = n * 2 ** level
        x = np.linspace(0.0, 1.0, m + 1)
        y0 = None
        if guess is not None:
            y0 = np.vstack([_state(guess, scene, a + (c - a) * x) for a, c, _ in scene.layers])
        t1 = time.perf_counter()
        prob, r, thetas = self._solve_robust(scene, x, 1e-12, m + 1, True, clock, y0=y0)
        t2 = time.perf_counter()
        return self._solution(scene, prob, r, t1 - t0, t2 - t1,
                              {"nodes_per_layer": m + 1, "n": n, "level": level, "adaptive": False},
                              {"continuation": thetas, "collocation_defect": prob.collocation_defect(r)})

    def _solve_tol(self, scene, tol, time_budget=None, times=None):
        """solve_bvp adapts its mesh to a residual tolerance; the answer's error in every
        reported quantity is then estimated by re-solving on the bisected adapted mesh
        without adaptation (order 4: the difference is 15/16 of the error), times SAFETY.
        The residual tolerance starts at 10·tol (capped at 1e-3) and is re-aimed from the
        observed estimate (error ∝ residual tolerance) until the estimate meets tol."""
        from edema_verify.certify import SAFETY
        from edema_verify.quantities import estimate_record, probe, relative_differences, steady_quantities, worst
        clock = self._deadline(time_budget)
        t0 = time.perf_counter()
        x = self.initial_mesh(scene)
        bvp_tol = min(1e-3, 10.0 * tol)
        history, prob, r, thetas = [], None, None, None
        for attempt in range(8):
            if r is None:
                prob, r, thetas = self._solve_robust(scene, x, bvp_tol, self.max_nodes, False, clock)
            else:   # warm start on the previous adapted mesh: it only grows where needed
                try:
                    prob, r = self._run(prob, r.x, r.y, bvp_tol, self.max_nodes, False, clock)
                except ConvergenceError as exc:
                    if "time budget" in str(exc):
                        raise
                    prob, r, thetas = self._solve_robust(scene, x, bvp_tol, self.max_nodes, False, clock)
            adapted = self._solution(scene, prob, r, 0.0, 0.0, {}, {})
            xb = np.sort(np.concatenate([r.x, 0.5 * (r.x[:-1] + r.x[1:])]))
            try:    # Newton on the bisected mesh from the adapted answer (one or two steps)
                rb = self._fixed_newton(prob, xb, r.sol(xb), clock)
            except _OutOfTime:
                raise ConvergenceError(f"collocation: the time budget of {clock[0]:g} s is exhausted "
                                       f"(fixed-mesh Newton on {xb.size} nodes)") from None
            except ConvergenceError:
                _, rb, _ = self._solve_robust(scene, xb, 1e-12, xb.size, True, clock, y0=prob.unscale(r.sol(xb)))
            fine = self._solution(scene, prob, rb, 0.0, 0.0, {}, {})
            P = probe(adapted)
            d = relative_differences(steady_quantities(adapted, P), steady_quantities(fine, P))
            est = {k: SAFETY * v * 16.0 / 15.0 for k, v in d.items()}
            history.append({"bvp_tol": bvp_tol, "nodes": int(r.x.size), "estimate": worst(est)})
            if worst(est) <= tol:
                t1 = time.perf_counter()
                sol = self._solution(scene, prob, r, 0.0, t1 - t0,
                                     {"nodes_per_layer": int(r.x.size), "adaptive": True, "bvp_tol": bvp_tol},
                                     {"continuation": thetas, "tol_history": history})
                sol.error_estimate = estimate_record(est, "bisected adapted mesh (order 4)", history=history)
                return sol
            bvp_tol = max(bvp_tol * max(0.01, min(0.5, 0.5 * tol / worst(est))), 1e-14)
        raise ConvergenceError(f"collocation: tolerance {tol:g} not met (last estimate {worst(est):.2e} "
                               f"with solve_bvp tol {bvp_tol:.1e})")


def _system(n, m, fun, bc, fun_jac, bc_jac, x, h, nl):
    """(col_fun, factor): scipy's collocation residual on the mesh x, and the banded LU of its
    global Jacobian at (y, p, y_middle, f, f_middle, bc_res): the entries of
    scipy.integrate._bvp.construct_global_jac (same formulas, same (i, j) pattern of
    compute_jac_indices, k = 0), placed straight into band storage in the order of
    :func:`_banded_order` (no sparse matrix is built) and factorised by Newton's banded LU."""
    from scipy.integrate import _bvp
    from edema_verify.newton import PermutedBanded, _BandedLU
    x_middle = x[:-1] + 0.5 * h
    i_jac, j_jac = _bvp.compute_jac_indices(n, m, 0)
    rp, cp, rinv, cinv = _banded_order(n, m, nl)
    rows, cols = rinv[i_jac], cinv[j_jac]
    hh = h[:, None, None]
    eye = np.identity(n)

    def col_fun(y, p):
        return _bvp.collocation_fun(fun, y, p, x, h)

    def factor(y, p, y_middle, f, f_middle, bc0):
        df_dy = np.transpose(fun_jac(x, y, p)[0], (2, 0, 1))
        df_dy_middle = np.transpose(fun_jac(x_middle, y_middle, p)[0], (2, 0, 1))
        dbc_dya, dbc_dyb, _ = bc_jac(y[:, 0], y[:, -1], p)
        d0 = -eye - hh / 6 * (df_dy[:-1] + 2 * df_dy_middle) - hh ** 2 / 12 * np.matmul(df_dy_middle, df_dy[:-1])
        d1 = eye - hh / 6 * (df_dy[1:] + 2 * df_dy_middle) + hh ** 2 / 12 * np.matmul(df_dy_middle, df_dy[1:])
        values = np.concatenate((d0.ravel(), d1.ravel(), np.ravel(dbc_dya), np.ravel(dbc_dyb)))
        if not np.all(np.isfinite(values)):
            raise np.linalg.LinAlgError("non-finite Jacobian entries")
        keep = values != 0.0
        r, c, d = rows[keep], cols[keep], values[keep]
        lo, up = int(max(0, (r - c).max())), int(max(0, (c - r).max()))
        ab = np.zeros((lo + up + 1, rp.size))
        ab[up + r - c, c] = d
        return _BandedLU(PermutedBanded(ab, lo, up, cp, rows=rp))

    return col_fun, factor


def _banded_order(n, m, nl):
    """(row order, column order) that make solve_bvp's global collocation Jacobian banded (the
    ``rows`` and ``perm`` of a :class:`edema_verify.newton.PermutedBanded`): the
    unknowns y[v, i] (column i·n + v) in physical order, layer by layer along s; the rows of
    interval i of layer ℓ next to them, the centre conditions first, each interface's four
    continuity conditions between its two layers, the outer two last. (solve_bvp stacks the
    layers on one s-mesh, so its own ordering couples s = 0 with s = 1 through the interface
    conditions, and its sparse LU fills in.)"""
    N = n * m
    v = np.arange(4)
    cols = [np.add.outer(np.arange(m) * n, 4 * l + v).ravel() for l in range(nl)]
    rows = [np.array([N - n, N - n + 1])]
    for l in range(nl):
        rows.append(np.add.outer(np.arange(m - 1) * n, 4 * l + v).ravel())
        if l < nl - 1:
            rows.append(N - n + 2 + 4 * l + v)
    rows.append(np.array([N - 2, N - 1]))
    rp, cp = np.concatenate(rows), np.concatenate(cols)
    rinv, cinv = np.empty(N, dtype=np.int64), np.empty(N, dtype=np.int64)
    rinv[rp], cinv[cp] = np.arange(N), np.arange(N)
    return rp, cp, rinv, cinv


def _to_state(e, R, scene, kinematics):
    """[et, S_RR, p, z] from a dict of u, du, p, dp at R."""
    _, et = physics.strains(R, e["u"], e["du"])
    Srr, _ = physics.stresses(e["du"], et, scene.lam, scene.mu, kinematics)
    m, _, _ = physics.fluid_coefficients(e["du"], et, kinematics)
    return np.array([et, Srr, e["p"], m * e["dp"]])


def _state(sol, scene, R):
    """[et, σ, p, z] of a Solution at R (for warm starts)."""
    return _to_state(sol.eval(R), R, scene, scene.kinematics)
