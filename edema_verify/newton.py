"""One damped Newton method for F(x) = 0 (sparse or dense Jacobian), shared by fd, fem and spectral.

Damping uses the affine-invariant natural monotonicity test (Deuflhard): a
step λ is accepted when the simplified Newton correction at x + λ dx, computed
with the same LU factors, satisfies ‖dx̄‖ ≤ (1 − λ/4) ‖dx‖. Convergence needs
both a small full step, ‖dx‖∞ ≤ xtol (1 + ‖x‖∞), and a small normwise
backward error ‖F(x)‖∞ / (‖Jac‖∞ ‖x‖∞ + ‖F(0)‖∞) ≤ ftol (≤ 1e3 ftol when the
step has stagnated at rounding level, where no iteration can reduce it; or a residual
in the subnormal range, e.g. Ȳ = 5e-324). A backward error at rounding level (≤ 100 eps)
is accepted with any step ≤ 1e-6: in an ill-conditioned system (Γ̄ = 0, Lp̄ = 1e-6) the
step is then rounding amplified by the condition number, which no iteration reduces.
After a full step the test is first tried on the simplified correction at the new iterate
(computed anyway by the monotonicity test, with the same factors): when it passes, no new
Jacobian is formed (a warm start that converges in one step costs one factorisation).
Anything else raises :class:`ConvergenceError`; nothing is returned quietly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import ConvergenceError

__all__ = ["verified_linear_step", "newton", "OutOfMemory", "NewtonResult", "ConvergenceError", "complex_step_jacobian", "ColouredJacobian", "continuation",
           "solve_nonlinear", "Banded", "PermutedBanded"]


class OutOfMemory(ConvergenceError):
    """A linear solve that does not fit in memory: no retry (warm start, continuation) can help."""


@dataclass
class NewtonResult:
    x: np.ndarray
    iterations: int
    residual: float          # final normwise backward error
    step: float              # final ‖dx‖∞ / (1 + ‖x‖∞)
    history: list
    lu: object = None        # the factors of the last Jacobian (``solve(b)``), at an iterate within one step of x


def newton(F, jac, x0, *, admissible=None, xtol=1e-10, ftol=1e-11, maxiter=50,
           lam_min=1.0 / 1024, F0=None, permc_spec=None) -> NewtonResult:
    """Solve F(x) = 0 from x0. ``jac(x)`` returns a sparse matrix; ``admissible(x)``
    (optional) rejects states such as J ≤ 0; ``F0`` is F at the zero state (the
    load scale of the backward error; defaults to F(0)); ``permc_spec``: SuperLU's column
    ordering of a sparse Jacobian (default COLAMD; "MMD_AT_PLUS_A" for a structurally
    symmetric one, e.g. 2-D Galerkin: a third of the fill)."""
    x = np.array(x0, dtype=float)
    if F0 is None:
        F0 = F(np.zeros_like(x))
    load = float(np.abs(F0).max()) if F0.size else 0.0
    Fx = F(x)
    history = []
    eps = np.finfo(float).eps

    def converged(x, Fx, dx, norm_A):
        """The test on a full step dx at x (and its record)."""
        ndx = float(np.abs(dx).max())
        nx = float(np.abs(x).max()) if x.size else 0.0
        scale = norm_A * nx + load
        berr = float(np.abs(Fx).max()) / scale if scale > 0 else float(np.abs(Fx).max())
        step = ndx / (1.0 + nx)
        history.append((berr, step))
        # converged; or stagnated at rounding (a full step changes nothing) with a small residual
        underflow = float(np.abs(Fx).max()) <= 1e3 * np.finfo(float).tiny      # loads below normal range
        at_rounding = berr <= 1e2 * eps and step <= 1e-6     # residual exact to rounding; the step is
        return at_rounding or (step <= xtol and (berr <= ftol or underflow or   # then conditioning noise
                                                 (step <= 1e3 * eps and berr <= 1e3 * ftol)))

    dbar = None
    for it in range(1, maxiter + 1):
        if not np.all(np.isfinite(Fx)):
            raise ConvergenceError(f"Newton: residual is not finite at iteration {it}")
        if dbar is not None and converged(x, Fx, dbar, norm_A):
            # the simplified correction at the accepted iterate (same factors) already meets the
            # test: the Jacobian there would change the step by O(|dx|²), far below xtol
            return NewtonResult(x + dbar, it - 1, history[-1][0], history[-1][1], history, lu)
        A = jac(x)
        lu = _factor(A, it, permc_spec)
        norm_A = A.norm_inf() if isinstance(A, Banded) else float(np.max(abs(A).sum(axis=1)))
        dx = -lu.solve(Fx)
        ndx = float(np.abs(dx).max())
        if not np.isfinite(ndx):
            raise ConvergenceError(f"Newton: non-finite step at iteration {it}")
        if converged(x, Fx, dx, norm_A):
            return NewtonResult(x + dx, it, history[-1][0], history[-1][1], history, lu)
        lam = 1.0
        while True:
            xn = x + lam * dx
            ok = admissible is None or admissible(xn)
            Fn = F(xn) if ok else None
            if ok and np.all(np.isfinite(Fn)):
                dbar = -lu.solve(Fn)
                if float(np.abs(dbar).max()) <= (1.0 - lam / 4.0) * ndx or ndx < 1e-14:
                    break
            lam *= 0.5
            if lam < lam_min:
                raise ConvergenceError(
                    f"Newton: damping failed at iteration {it} (step factor < {lam_min:g}); "
                    f"last backward error {history[-1][0]:.3e}, step {history[-1][1]:.3e}")
        if lam < 1.0:
            dbar = None
        x, Fx = xn, Fn
    raise ConvergenceError(f"Newton: no convergence in {maxiter} iterations; "
                           f"last backward error {history[-1][0]:.3e}, step {history[-1][1]:.3e}")


class Banded:
    """A square banded matrix in LAPACK band storage: ``ab[u + i − j, j] = A[i, j]`` for
    −l ≤ j − i ≤ u (``ab`` has l + u + 1 rows). Newton factorises it with LAPACK's gbtrf
    (partial pivoting) instead of a general sparse LU."""

    def __init__(self, ab, l, u):
        self.ab, self.l, self.u = ab, l, u
        self.shape = (ab.shape[1], ab.shape[1])

    def _diagonals(self):
        """(band row k, column slice, row slice) of every stored diagonal: ab[k, j] = A[j − (u − k), j]."""
        n = self.shape[0]
        for k in range(self.ab.shape[0]):
            d = self.u - k
            j0, j1 = max(0, d), min(n, n + d)
            yield k, slice(j0, j1), slice(j0 - d, j1 - d)

    def norm_inf(self) -> float:
        """max_i Σ_j |A_ij|."""
        rows = np.zeros(self.shape[0])
        for k, j, i in self._diagonals():
            rows[i] += np.abs(self.ab[k, j])
        return float(rows.max()) if rows.size else 0.0

    def toarray(self):
        A = np.zeros(self.shape)
        for k, j, i in self._diagonals():
            A[np.arange(i.start, i.stop), np.arange(j.start, j.stop)] = self.ab[k, j]
        return A


class PermutedBanded(Banded):
    """A square matrix A whose permutation A[rows][:, perm] is banded, stored as that banded
    matrix (``ab``, l, u); ``rows`` defaults to ``perm`` (a symmetric permutation: a 1-D Galerkin
    Jacobian with its dofs in mesh order). Products and solves are in A's own ordering."""

    def __init__(self, ab, l, u, perm, rows=None):
        super().__init__(ab, l, u)
        self.perm = np.asarray(perm)
        self.rows = self.perm if rows is None else np.asarray(rows)

    def toarray(self):
        B = super().toarray()
        A = np.empty_like(B)
        A[np.ix_(self.rows, self.perm)] = B
        return A

    def __matmul__(self, v):
        """A v, in O(N (l + u)): (A v)[rows] = B v[perm]."""
        w = np.asarray(v, dtype=float)[self.perm]
        z = np.zeros_like(w)
        for k, j, i in self._diagonals():
            z[i] += self.ab[k, j] * w[j]
        out = np.empty_like(z)
        out[self.rows] = z
        return out


class _BandedLU:
    def __init__(self, B: Banded):
        from scipy.linalg import lapack
        ab = np.zeros((2 * B.l + B.u + 1, B.shape[0]))
        ab[B.l:] = B.ab
        self._lu, self._piv, info = lapack.dgbtrf(ab, B.l, B.u, overwrite_ab=True)
        if info != 0:
            raise np.linalg.LinAlgError(f"banded LU: {'singular' if info > 0 else 'bad argument'} (info {info})")
        self._trs, self._l, self._u = lapack.dgbtrs, B.l, B.u
        self._perm, self._rows = getattr(B, "perm", None), getattr(B, "rows", None)

    def solve(self, b):
        """x with A x = b (for a PermutedBanded A: B z = b[rows], x[perm] = z)."""
        if self._perm is None:
            x, info = self._trs(self._lu, self._l, self._u, b, self._piv)
            return x
        z, info = self._trs(self._lu, self._l, self._u, np.asarray(b, dtype=float)[self._rows], self._piv)
        x = np.empty_like(z)
        x[self._perm] = z
        return x


class _Dense:
    """LAPACK getrf/getrs on a dense ndarray (spectral's small systems: the wrappers'
    checks cost more than the factorisation)."""

    def __init__(self, A):
        from scipy.linalg import lapack
        if not np.all(np.isfinite(A)):
            raise ValueError("the matrix has non-finite entries")
        self._lu, self._piv, info = lapack.dgetrf(A)
        if info != 0:
            raise np.linalg.LinAlgError("exactly singular" if info > 0 else f"bad argument (info {info})")
        self._trs = lapack.dgetrs

    def solve(self, b):
        x, info = self._trs(self._lu, self._piv, b)
        return x


def verified_linear_step(R, R0, A, x, I, ftol, what):
    """The normwise backward error of one linear step on the free rows ``I``,
    max|R_I| / (‖A‖_∞ max|x| + max|R0_I|) (R0 the residual before the step, R after); raises
    ConvergenceError naming ``what`` unless x is finite and the error ≤ ``ftol``."""
    scale = float(abs(A).sum(axis=1).max()) * float(np.max(np.abs(x), initial=0.0)) + \
        float(np.max(np.abs(R0[I]), initial=0.0))
    berr = float(np.max(np.abs(R[I]), initial=0.0)) / scale if scale > 0 else 0.0
    if not (np.all(np.isfinite(x)) and berr <= ftol):
        raise ConvergenceError(f"{what} is not verified: backward error {berr:.2e} > {ftol:g}")
    return berr


def _factor(A, it, permc_spec=None):
    """LU factors: sparse SuperLU, LAPACK for a dense ndarray (spectral) or a :class:`Banded` matrix (fd)."""
    try:
        if isinstance(A, np.ndarray):
            return _Dense(A)
        if isinstance(A, Banded):
            return _BandedLU(A)
        return spla.splu(sp.csc_matrix(A), permc_spec=permc_spec or "COLAMD")
    except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
        raise ConvergenceError(f"Newton: singular Jacobian at iteration {it} ({exc})") from None
    except MemoryError:
        raise OutOfMemory(f"Newton: the LU factors of the {A.shape[0]}-unknown Jacobian do not fit in memory "
                               f"(iteration {it}); a coarser resolution or a looser tol") from None


class ColouredJacobian:
    """Sparse Jacobians by complex-step differentiation with column colouring.

    ``pattern`` is a sparse matrix whose non-zeros cover those of the Jacobian;
    ``groups`` lists column-index arrays whose columns never share a row. Exact to
    rounding (no subtractive cancellation); the colouring's index arrays are built
    once, so each Jacobian costs ``len(groups)`` complex residuals and one CSC build."""

    def __init__(self, pattern, groups):
        P = sp.csc_matrix(pattern)
        self.n = P.shape[1]
        self.plan = []
        rows, cols = [], []
        for g in groups:
            g = np.asarray(g)
            sub = P[:, g].tocoo()
            self.plan.append((g, sub.row))
            rows.append(sub.row)
            cols.append(g[sub.col])
        r, c = np.concatenate(rows), np.concatenate(cols)
        order = np.lexsort((r, c))                          # CSC order: by column, then row
        self._order = order
        self._indices = r[order].astype(np.int32)
        self._indptr = np.searchsorted(c[order], np.arange(self.n + 1)).astype(np.int32)

    def __call__(self, F, x):
        h = 1e-200
        vals = []
        for g, rows in self.plan:
            xc = x.astype(complex)
            xc[g] += 1j * h
            vals.append(F(xc).imag[rows] / h)
        data = np.concatenate(vals)[self._order]
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.n, self.n))


def complex_step_jacobian(F, x, pattern, groups):
    """One sparse Jacobian of F at x (see :class:`ColouredJacobian`)."""
    return ColouredJacobian(pattern, groups)(F, x)


def continuation(solve_at, x_start, *, first=0.5, min_step=1.0 / 512, max_steps=200):
    """Load continuation θ: 0 → 1. ``solve_at(θ, guess)`` returns a NewtonResult
    or raises ConvergenceError. The predictor scales the last solution by θ_new/θ.
    Returns ``(result, thetas)``; raises ConvergenceError when the step collapses."""
    theta, x, step = 0.0, np.asarray(x_start, dtype=float), first
    thetas, res = [], None
    for _ in range(max_steps):
        t = min(1.0, theta + step)
        guess = x * (t / theta) if theta > 0 else x * t
        try:
            res = solve_at(t, guess)
        except OutOfMemory:
            raise
        except ConvergenceError as exc:
            step *= 0.5
            if step < min_step:
                raise ConvergenceError(f"continuation stalled at load factor {theta:.4g} "
                                       f"(step < {min_step:g}): {exc}") from None
            continue
        theta, x = t, res.x
        thetas.append(t)
        if theta >= 1.0:
            return res, thetas
        step = min(1.5 * step, 1.0)
    raise ConvergenceError(f"continuation did not reach full load in {max_steps} steps (at {theta:.4g})")


def solve_nonlinear(scene, make_system, guess_for, warm=None, **newton_opts):
    """Newton from the small-strain twin's solution, then load continuation on failure.

    ``make_system(scene)`` returns an object with residual/jacobian/admissible;
    ``guess_for(system)`` a starting vector; ``warm`` an optional better start
    (e.g. a coarser solution) tried first. Returns ``(system, NewtonResult, info)``.
    Shared by fd and fem.
    """
    sysm = make_system(scene)
    F0 = sysm.residual(np.zeros_like(guess_for(sysm)))
    x0 = guess_for(sysm)
    info = {"continuation": None}
    if warm is not None:
        try:
            res = newton(sysm.residual, sysm.jacobian, warm, admissible=sysm.admissible, F0=F0, **newton_opts)
            info["warm_start"] = True
            return sysm, res, info
        except OutOfMemory:
            raise
        except ConvergenceError:
            pass
    if scene.kinematics == "small":
        res = newton(sysm.residual, sysm.jacobian, x0, F0=F0, **newton_opts)
        return sysm, res, info
    lin = make_system(scene.replace(kinematics="small"))
    try:
        x_lin = newton(lin.residual, lin.jacobian, x0, F0=F0, **newton_opts).x
    except OutOfMemory:
        raise
    except ConvergenceError:
        x_lin = x0
    try:
        res = newton(sysm.residual, sysm.jacobian, x_lin, admissible=sysm.admissible, F0=F0, **newton_opts)
        return sysm, res, info
    except OutOfMemory:
        raise
    except ConvergenceError as first:
        def at(theta, guess):
            st = sysm if theta == 1.0 else make_system(scene.loaded(theta))
            return newton(st.residual, st.jacobian, guess, admissible=st.admissible, F0=F0, **newton_opts)
        try:
            res, thetas = continuation(at, x_lin)
        except ConvergenceError as exc:
            raise ConvergenceError(f"direct Newton failed ({first}); {exc}") from None
        info["continuation"] = thetas
        return sysm, res, info
