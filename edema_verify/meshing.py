"""Meridian meshes of the ball with lesions: the half-disc {(ρ, z): ρ ≥ 0, ρ² + z² ≤ 1}.

The coarse mesh comes from gmsh (an optional dependency: ``pip install
edema-verify[mesh]``; it is imported only inside :func:`coarse_mesh`): the half-disc
is fragmented with every lesion's half-disc, so the lesion circles are element edges
(conforming interfaces), and each triangle is tagged by the region it lies in.
Refinement is done here, not by gmsh, for three reasons: the levels must be nested
for Richardson (each triangle is split in four in its own reference coordinates, so
a level's function space contains the previous one's except next to the curves);
new nodes on the curves must lie on them (a child edge on the outer circle or a
lesion circle gets its vertex and its geometry midpoint on the exact circle); and
the parent of every element is known, with no gmsh run per level.

Geometry is quadratic (isoparametric P2): every edge carries a geometry midpoint,
on the exact circle for curve edges and the image of the reference midpoint under
the parent's quadratic map for the others, so a P2 field keeps its third order in
L² (a polygonal boundary or interface costs it an order: tests/test_axisym.py
measures both). :meth:`MeridianMesh.skfem` returns scikit-fem's curved ``MeshTri2``
(or the straight ``MeshTri1``) with the boundaries "outer" and "axis" and a
subdomain per region; :meth:`MeridianMesh.check` rejects inverted, degenerate or
untagged elements and curve nodes off their curves.

Regions: 0 the tissue, i + 1 lesion i. Curves: 0 the outer circle, 1 the axis
ρ = 0, i + 2 the circle of lesion i.
"""
from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from .errors import ConvergenceError, Unsupported

__all__ = ["MeshError", "MeridianMesh", "coarse_mesh", "meridian_mesh", "locate", "p2_shape", "map_jacobian", "inv2",
           "GMSH_HINT"]

GMSH_HINT = "gmsh is needed for lesion meshes: pip install edema-verify[mesh]"
OUTER, AXIS = 0, 1
_lock = threading.Lock()          # gmsh is one global state


class MeshError(ConvergenceError):
    """A mesh failed its checks (inverted, degenerate or untagged elements, nodes off a curve)."""


def p2_shape(xi, eta):
    """P2 shape functions (6, ...) in scikit-fem's order (vertices 0, 1, 2; edges 01, 12, 02)
    and their reference derivatives (2, 6, ...)."""
    xi, eta = np.asarray(xi, dtype=float), np.asarray(eta, dtype=float)
    l0 = 1.0 - xi - eta
    N = np.empty((6,) + xi.shape)
    N[0], N[1], N[2] = l0 * (2 * l0 - 1), xi * (2 * xi - 1), eta * (2 * eta - 1)
    N[3], N[4], N[5] = 4 * l0 * xi, 4 * xi * eta, 4 * l0 * eta
    d = np.zeros((2, 6) + xi.shape)
    d[0, 0] = d[1, 0] = 1 - 4 * l0
    d[0, 1] = 4 * xi - 1
    d[1, 2] = 4 * eta - 1
    d[0, 3], d[1, 3] = 4 * (l0 - xi), -4 * xi
    d[0, 4], d[1, 4] = 4 * eta, 4 * xi
    d[0, 5], d[1, 5] = -4 * eta, 4 * (l0 - eta)
    return N, d


def map_jacobian(Xe, dN):
    """∂x_d/∂ξ_a (2, 2, k) of element maps with nodes Xe (2, nl, k) and shape derivatives dN (2, nl, k)."""
    return np.einsum("dlk,alk->dak", Xe, dN)


def inv2(D):
    """Inverse of 2×2 matrices stored as (2, 2, k), and their determinants."""
    det = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
    return np.array([[D[1, 1], -D[0, 1]], [-D[1, 0], D[0, 0]]]) / det, det


@dataclass(frozen=True)
class Circle:
    """A curve of the meridian: a circle about (0, zc) of radius r (the axis has r = 0)."""
    zc: float
    r: float

    def snap(self, P):
        """The closest points on the circle (the axis: ρ = 0) of points P (2, k)."""
        P = np.array(P, dtype=float)
        if self.r == 0.0:
            P[0] = 0.0
            return P
        d = P - np.array([[0.0], [self.zc]])
        n = np.hypot(d[0], d[1])
        out = np.array([[0.0], [self.zc]]) + self.r * d / n
        out[0] = np.where(P[0] == 0.0, 0.0, out[0])    # points on the axis stay on it
        return out

    def distance(self, P):
        P = np.asarray(P, dtype=float)
        if self.r == 0.0:
            return np.abs(P[0])
        return np.abs(np.hypot(P[0], P[1] - self.zc) - self.r)


@dataclass(frozen=True, eq=False)
class MeridianMesh:
    """Vertices ``p`` (2, nv), triangles ``t`` (3, nel) (indices sorted per column), geometry
    midpoints ``mid`` (2, nf) in scikit-fem's facet order, ``region`` (nel,), ``facet_curve``
    (nf,) (−1: no curve), the ``curves`` and the resolution (n, level)."""
    p: np.ndarray
    t: np.ndarray
    mid: np.ndarray
    region: np.ndarray
    facet_curve: np.ndarray
    curves: tuple
    region_names: tuple
    n: int = 0
    level: int = 0
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, p, t, region, curves, region_names, n=0, level=0, mid=None, facet_curve=None):
        """A mesh from vertices and triangles; without ``mid``/``facet_curve`` the curve facets are
        found (boundary: axis if ρ = 0 at both ends, else outer; interior facets between regions:
        the lesion's circle), their vertices snapped onto the curves and their midpoints placed on them."""
        from skfem import MeshTri1
        t = np.sort(np.asarray(t, dtype=np.int64), axis=0)
        p = np.array(p, dtype=float)
        m1 = MeshTri1(np.ascontiguousarray(p), np.ascontiguousarray(t))
        f = m1.facets
        if facet_curve is None:
            facet_curve = np.full(f.shape[1], -1, dtype=np.int64)
            f2t = m1.f2t
            bnd = f2t[1] < 0
            on_axis = (p[0, f[0]] == 0.0) & (p[0, f[1]] == 0.0)
            facet_curve[bnd & on_axis] = AXIS
            facet_curve[bnd & ~on_axis] = OUTER
            inner = ~bnd
            ra, rb = region[f2t[0]], np.where(inner, region[np.maximum(f2t[1], 0)], -1)
            iface = inner & (ra != rb)
            facet_curve[iface] = 1 + np.maximum(ra, rb)[iface]
            for c in np.unique(facet_curve[facet_curve >= 0]):
                vs = np.unique(f[:, facet_curve == c])
                p[:, vs] = curves[c].snap(p[:, vs])
        if mid is None:
            mid = 0.5 * (p[:, f[0]] + p[:, f[1]])
            for c in np.unique(facet_curve[facet_curve >= 0]):
                sel = facet_curve == c
                mid[:, sel] = _curve_midpoint(curves[c], p[:, f[0, sel]], p[:, f[1, sel]])
        return cls(p=p, t=t, mid=np.asarray(mid, dtype=float), region=np.asarray(region, dtype=np.int64),
                   facet_curve=np.asarray(facet_curve, dtype=np.int64), curves=tuple(curves),
                   region_names=tuple(region_names), n=n, level=level)

    # ---- topology (scikit-fem's) ------------------------------------------------
    @functools.cached_property
    def _m1(self):
        from skfem import MeshTri1
        return MeshTri1(np.ascontiguousarray(self.p), np.ascontiguousarray(self.t))

    @property
    def facets(self):
        return self._m1.facets

    @property
    def t2f(self):
        return self._m1.t2f

    @property
    def nel(self) -> int:
        return self.t.shape[1]

    def nodes(self):
        """The six geometry nodes of every element, (2, 6, nel)."""
        return np.concatenate([self.p[:, self.t], self.mid[:, self.t2f]], axis=1)

    def facets_on(self, curve: int):
        return np.flatnonzero(self.facet_curve == curve)

    # ---- refinement -----------------------------------------------------------
    def refined(self) -> "MeridianMesh":
        """Every triangle split in four in its reference coordinates (module docstring)."""
        nv = self.p.shape[1]
        t, t2f = self.t, self.t2f
        loc = np.vstack([t, nv + t2f])                     # (6, nel): v0, v1, v2, m01, m12, m02
        children = [(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)]
        new_t = np.hstack([loc[list(c)] for c in children])
        new_region = np.tile(self.region, 4)
        new_p = np.hstack([self.p, self.mid])
        ref = np.array([[0, 0], [1, 0], [0, 1], [.5, 0], [.5, .5], [0, .5]], dtype=float)
        X6 = self.nodes()                                  # (2, 6, nel)
        # child edges: (local a, local b, parent facet slot or -1 for an interior edge)
        edges = [(0, 3, 0), (3, 1, 0), (1, 4, 1), (4, 2, 1), (0, 5, 2), (5, 2, 2), (3, 4, -1), (4, 5, -1), (3, 5, -1)]
        ends, mids, curve = [], [], []
        for a, b, slot in edges:
            xi, eta = 0.5 * (ref[a] + ref[b])
            N, _ = p2_shape(np.array(xi), np.array(eta))
            mids.append(np.einsum("k,dke->de", N, X6))
            ends.append(np.vstack([loc[a], loc[b]]))
            curve.append(self.facet_curve[t2f[slot]] if slot >= 0 else np.full(self.nel, -1))
        ends, mids, curve = np.hstack(ends), np.hstack(mids), np.concatenate(curve)
        for c in np.unique(curve[curve >= 0]):
            sel = curve == c
            mids[:, sel] = _curve_midpoint(self.curves[c], new_p[:, ends[0, sel]], new_p[:, ends[1, sel]])
        from skfem import MeshTri1
        new_t = np.sort(new_t, axis=0)
        f = MeshTri1(np.ascontiguousarray(new_p), np.ascontiguousarray(new_t)).facets
        key = lambda e: (np.minimum(e[0], e[1]).astype(np.int64) * (new_p.shape[1] + 1)
                         + np.maximum(e[0], e[1]).astype(np.int64))      # int64: no overflow
        order = np.argsort(key(f))
        idx = order[np.searchsorted(key(f)[order], key(ends))]
        mid = np.empty((2, f.shape[1]))
        fc = np.full(f.shape[1], -1, dtype=np.int64)
        mid[:, idx] = mids
        fc[idx] = curve
        child = MeridianMesh(p=new_p, t=new_t, mid=mid, region=new_region, facet_curve=fc, curves=self.curves,
                             region_names=self.region_names, n=self.n, level=self.level + 1)
        child._cache["parent"] = self          # the nested hierarchy (axisym's multigrid)
        return child

    def straightened(self, curves) -> "MeridianMesh":
        """The same mesh with the edges on ``curves`` straight (chord midpoints): the polygonal
        geometry, for studies of what curved elements buy. Not for refinement."""
        mid = self.mid.copy()
        sel = np.isin(self.facet_curve, list(curves))
        f = self.facets
        mid[:, sel] = 0.5 * (self.p[:, f[0, sel]] + self.p[:, f[1, sel]])
        return MeridianMesh(p=self.p, t=self.t, mid=mid, region=self.region, facet_curve=self.facet_curve,
                            curves=self.curves, region_names=self.region_names, n=self.n, level=self.level)

    # ---- scikit-fem ---------------------------------------------------------------
    def skfem(self, curved: bool = True):
        """scikit-fem mesh: ``MeshTri2`` with the quadratic geometry (curved) or the straight
        ``MeshTri1``; boundaries "outer", "axis"; subdomains named by ``region_names``."""
        key = ("skfem", curved)
        if key not in self._cache:
            from skfem import MeshTri1, MeshTri2
            m = (MeshTri2(np.hstack([self.p, self.mid]), np.ascontiguousarray(self.t), sort_t=False) if curved
                 else MeshTri1(np.ascontiguousarray(self.p), np.ascontiguousarray(self.t), sort_t=False))
            m = m.with_boundaries({"outer": self.facets_on(OUTER), "axis": self.facets_on(AXIS)})
            m = m.with_subdomains({nm: np.flatnonzero(self.region == i) for i, nm in enumerate(self.region_names)})
            self._cache[key] = m
        return self._cache[key]

    # ---- checks ---------------------------------------------------------------
    def jacobians(self, curved: bool = True, pts=None):
        """det of the element map at reference points ``pts`` (2, k) (default: the six nodes, the
        centroid and a 6-point rule), shape (nel, k)."""
        if pts is None:
            pts = np.array([[0, 1, 0, .5, .5, 0, 1 / 3, 2 / 3, 1 / 6, 1 / 6, .1, .8, .1],
                            [0, 0, 1, 0, .5, .5, 1 / 3, 1 / 6, 2 / 3, 1 / 6, .1, .1, .8]])
        X6 = self.nodes()
        if not curved:
            X6 = X6.copy()
            X6[:, 3] = 0.5 * (X6[:, 0] + X6[:, 1])
            X6[:, 4] = 0.5 * (X6[:, 1] + X6[:, 2])
            X6[:, 5] = 0.5 * (X6[:, 0] + X6[:, 2])
        _, dN = p2_shape(pts[0], pts[1])                   # (2, 6, k)
        D = np.einsum("ake,bkq->eqab", X6, dN)             # (nel, k, 2 (x), 2 (ref))
        return D[..., 0, 0] * D[..., 1, 1] - D[..., 0, 1] * D[..., 1, 0]

    def check(self, curved: bool = True, min_ratio: float = 0.05, min_angle: float = 5.0) -> dict:
        """Raise :class:`MeshError` unless every element is tagged with a known region, no element
        is inverted or degenerate (its map's Jacobian keeps one sign with min/max ≥ ``min_ratio``,
        straight angles ≥ ``min_angle`` degrees), the boundary is exactly the outer circle and the
        axis, and every curve vertex and midpoint lies on its curve. Returns the statistics."""
        nr = len(self.region_names)
        if self.region.shape != (self.nel,) or np.any((self.region < 0) | (self.region >= nr)):
            raise MeshError(f"untagged elements: {int(np.sum((self.region < 0) | (self.region >= nr)))}")
        f2t = self._m1.f2t
        bnd = f2t[1] < 0
        if np.any(bnd & ~np.isin(self.facet_curve, (OUTER, AXIS))):
            raise MeshError("boundary facets that are neither the outer circle nor the axis")
        inner = ~bnd
        rb = np.where(inner, self.region[np.maximum(f2t[1], 0)], -1)
        iface = inner & (self.region[f2t[0]] != rb)
        if np.any(self.facet_curve[iface] < 2) or np.any(self.facet_curve[~iface & inner] >= 0):
            raise MeshError("interface facets do not match the region tags")
        off = 0.0
        f = self.facets
        for c in np.unique(self.facet_curve[self.facet_curve >= 0]):
            sel = self.facet_curve == c
            pts = np.hstack([self.p[:, f[0, sel]], self.p[:, f[1, sel]], self.mid[:, sel]])
            off = max(off, float(np.max(self.curves[c].distance(pts))))
        if off > 1e-12:
            raise MeshError(f"curve nodes off their curve by {off:.2e}")
        if np.any(self.p[0] < 0.0):
            raise MeshError("vertices with ρ < 0")
        J = self.jacobians(curved)
        sgn = np.sign(J[:, 6:7])
        ratio = np.min(J * sgn, axis=1) / np.max(J * sgn, axis=1)
        if np.any(ratio < min_ratio) or np.any(J[:, 6] == 0.0):
            raise MeshError(f"inverted or degenerate elements: {int(np.sum(ratio < min_ratio))} "
                            f"(worst Jacobian ratio {float(np.min(ratio)):.3g} < {min_ratio})")
        P = self.p[:, self.t]
        ang = []
        for i in range(3):
            a, b, c = P[:, i], P[:, (i + 1) % 3], P[:, (i + 2) % 3]
            u, v = b - a, c - a
            ang.append(np.degrees(np.arctan2(np.abs(u[0] * v[1] - u[1] * v[0]), np.sum(u * v, axis=0))))
        amin = float(np.min(ang))
        if amin < min_angle:
            raise MeshError(f"degenerate element: smallest angle {amin:.2f} degrees < {min_angle}")
        return {"elements": int(self.nel), "vertices": int(self.p.shape[1]), "min_angle_deg": amin,
                "min_jacobian_ratio": float(np.min(ratio)), "curve_offset": off}

    def areas(self, curved: bool = True):
        """Meridian area of every region (exact quadrature of the element maps)."""
        from skfem import Basis, ElementTriP0, Functional
        b = Basis(self.skfem(curved), ElementTriP0(), intorder=4)
        a = Functional(lambda w: 1.0 + 0.0 * w.x[0]).elemental(b)
        return np.bincount(self.region, a, minlength=len(self.region_names))


def _curve_midpoint(curve, A, B):
    """The point of ``curve`` halfway between A and B (both on it): the arc midpoint."""
    if curve.r == 0.0:
        return np.vstack([np.zeros(A.shape[1]), 0.5 * (A[1] + B[1])])
    return curve.snap(0.5 * (A + B))


# ---- the coarse mesh (gmsh) --------------------------------------------------------
def _import_gmsh():
    try:
        import gmsh
    except ImportError:
        raise Unsupported(GMSH_HINT) from None
    return gmsh


def coarse_mesh(lesions, n: int, symmetric: bool = False, lesion_cells: int = 3, base_n=None) -> MeridianMesh:
    """The coarse meridian mesh (gmsh) for spherical lesions on the axis, ``lesions`` =
    ((z_c, a), ...): element size h = 1/n, at most a/3 next to a lesion circle (growing
    from there at slope ½; ``lesion_cells`` sets that a/3); with ``base_n``, base_n/n times the
    size field of n = base_n (the whole mesh, grading included, scaled by one factor).
    ``symmetric`` meshes z ≥ 0 and mirrors it (every lesion centred at the origin), so the mesh is
    exactly symmetric about z = 0."""
    gmsh = _import_gmsh()
    scale = 1.0 if base_n is None else base_n / n
    h = 1.0 / (n if base_n is None else base_n)
    circles = [Circle(0.0, 1.0), Circle(0.0, 0.0)] + [Circle(float(zc), float(a)) for zc, a in lesions]
    h_les = [min(h, a / float(lesion_cells)) for _, a in lesions]

    def size(dim, tag, x, y, z, lc):
        s = h
        for (zc, a), hl in zip(lesions, h_les):
            s = min(s, hl + 0.5 * abs(math.hypot(x, y - zc) - a))
        return scale * s

    with _lock:
        started = not gmsh.isInitialized()
        if started:
            gmsh.initialize(readConfigFiles=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.option.setNumber("General.NumThreads", 1)
            name = f"edema-meridian-{id(lesions)}"
            gmsh.model.add(name)
            occ = gmsh.model.occ
            disks = [occ.addDisk(0, 0, 0, 1, 1)] + [occ.addDisk(0, zc, 0, a, a) for zc, a in lesions]
            lo = 0.0 if symmetric else -2.0
            keep = occ.addRectangle(0, lo, 0, 2, 2 - lo)
            halves, _ = occ.intersect([(2, d) for d in disks], [(2, keep)], removeObject=True, removeTool=True)
            if len(halves) > 1:
                occ.fragment(halves[:1], halves[1:])
            occ.synchronize()
            for opt, v in (("Mesh.MeshSizeExtendFromBoundary", 0), ("Mesh.MeshSizeFromPoints", 0),
                           ("Mesh.MeshSizeFromCurvature", 0), ("Mesh.Algorithm", 6), ("Mesh.MeshSizeMax", scale * h)):
                gmsh.option.setNumber(opt, v)
            gmsh.model.mesh.setSizeCallback(size)
            gmsh.model.mesh.generate(2)
            tags, xyz, _ = gmsh.model.mesh.getNodes()
            xyz = xyz.reshape(-1, 3)
            index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
            index[tags] = np.arange(tags.size)
            tri, owner = [], []
            for dim, tag in gmsh.model.getEntities(2):
                types, _, nodes = gmsh.model.mesh.getElements(dim, tag)
                for ty, nd in zip(types, nodes):
                    if ty == 2:                                   # 3-node triangle
                        tri.append(index[np.asarray(nd, dtype=np.int64)].reshape(-1, 3).T)
                        owner.append(np.full(tri[-1].shape[1], tag))
            gmsh.model.remove()
        finally:
            if started:
                gmsh.finalize()
    t, owner = np.hstack(tri), np.concatenate(owner)
    used = np.unique(t)
    renum = np.full(xyz.shape[0], -1, dtype=np.int64)
    renum[used] = np.arange(used.size)
    p, t = xyz[used, :2].T.copy(), renum[t]
    p[0, np.abs(p[0]) < 1e-12] = 0.0
    # each gmsh surface lies in one region: the region of most of its triangles' centroids
    centroid = p[:, t].mean(axis=1)
    inside = np.zeros(t.shape[1], dtype=np.int64)
    for i, (zc, a) in enumerate(lesions):
        inside[np.hypot(centroid[0], centroid[1] - zc) < a] = i + 1
    region = np.empty_like(inside)
    for tag in np.unique(owner):
        sel = owner == tag
        region[sel] = np.bincount(inside[sel]).argmax()
    if symmetric:
        p[1, np.abs(p[1]) < 1e-12] = 0.0
        p, t = _mirror(p, t)
        region = np.tile(region, 2)
    names = ("tissue",) + tuple(f"lesion{i}" for i in range(len(lesions)))
    return MeridianMesh.build(p, t, region, circles, names, n=n, level=0)


def _mirror(p, t):
    """The mesh of z ≥ 0 reflected to z ≤ 0 (vertices on z = 0 shared)."""
    lower = np.flatnonzero(p[1] > 0.0)
    new = np.arange(p.shape[1])
    new[lower] = p.shape[1] + np.arange(lower.size)
    q = np.hstack([p, p[:, lower] * np.array([[1.0], [-1.0]])])
    return q, np.hstack([t, new[t]])


@functools.lru_cache(maxsize=24)
def meridian_mesh(lesions: tuple, n: int, level: int = 0, symmetric: bool = False, lesion_cells: int = 3,
                  base_n=None) -> MeridianMesh:
    """The checked mesh (n, level) for ``lesions`` = ((z_c, a), ...), cached (levels are built from
    the cached previous level, so they are nested); ``lesion_cells``, ``base_n``: :func:`coarse_mesh`."""
    m = (coarse_mesh(lesions, n, symmetric, lesion_cells, base_n) if level == 0
         else meridian_mesh(lesions, n, level - 1, symmetric, lesion_cells, base_n).refined())
    m.check(curved=True)
    return m


# ---- point location ---------------------------------------------------------------
def locate(mesh: MeridianMesh, P, curved: bool = True, candidates: int = 8, degree: int = 2):
    """Element and reference coordinates (ξ, η) of meridian points P (2, k). Each point is tried
    in the ``candidates`` elements with the nearest centroids: with the straight triangle's
    barycentric coordinates (exact for affine elements); points left over, or found in a
    curved element, by Newton on the quadratic map of every candidate, keeping the one that
    contains the point (for a point just outside the discrete domain, the nearest). ``degree``
    3 or 4: the P_k geometry of :func:`high_order_geometry` instead.
    Returns (elem (k,), ref (2, k))."""
    from scipy.spatial import cKDTree
    P = np.asarray(P, dtype=float)
    gk = degree if degree > 2 else 2
    key = ("tree", curved) if gk == 2 else ("tree-ho", gk)
    if gk > 2 and key not in mesh._cache:
        Xg = high_order_geometry(mesh, gk)[1]
        lam = np.stack([1.0 - _lagrange_element(gk).doflocs[:, 0] - _lagrange_element(gk).doflocs[:, 1],
                        _lagrange_element(gk).doflocs[:, 0], _lagrange_element(gk).doflocs[:, 1]])   # (3, nloc)
        straight = np.einsum("dve,vl->dle", Xg[:, :3], lam)
        affine = np.all(np.abs(Xg - straight) <= 1e-14, axis=(0, 1))
        mesh._cache[key] = (cKDTree(Xg[:, :3].mean(axis=1).T), Xg, affine)
    if key not in mesh._cache:
        X6 = mesh.nodes()
        straight = 0.5 * (X6[:, [0, 1, 0]] + X6[:, [1, 2, 2]])
        if not curved:
            X6 = X6.copy()
            X6[:, 3:] = straight
        affine = np.all(np.abs(X6[:, 3:] - straight) <= 1e-14, axis=(0, 1))
        mesh._cache[key] = (cKDTree(X6[:, :3].mean(axis=1).T), X6, affine)
    tree, X6, affine = mesh._cache[key]
    k = min(candidates, mesh.nel)
    _, cand = tree.query(P.T, k=k)
    cand = cand.reshape(P.shape[1], k)
    npt = P.shape[1]
    elem = np.full(npt, -1)
    ref = np.zeros((2, npt))
    todo = np.arange(npt)
    for j in range(k):                                       # straight triangles, nearest first
        if todo.size == 0:
            break
        e = cand[todo, j]
        r = _barycentric(X6[:, :3, e], P[:, todo])
        inside = _outside(r) <= 1e-12
        hit = inside & affine[e]
        elem[todo[hit]], ref[:, todo[hit]] = e[hit], r[:, hit]
        todo = todo[~hit]
    if todo.size:                                           # curved candidates: Newton on the map
        E = cand[todo].ravel()
        tgt = np.repeat(P[:, todo], k, axis=1)
        r = _barycentric(X6[:, :3, E], tgt)
        # Newton only where the straight triangle is near (a curved element differs from it by its
        # sagitta, a small fraction of its size); a point with no near candidate keeps them all
        near = (_outside(r) <= NEWTON_REACH).reshape(-1, k)
        near[~near.any(axis=1)] = True
        live = np.flatnonzero(near.ravel())
        Xe, t, rl = X6[:, :, E[live]], tgt[:, live], r[:, live]
        for _ in range(10):
            N, dN = lagrange_shape(gk, rl[0], rl[1])
            x = np.einsum("dlk,lk->dk", Xe, N)
            Di, _ = inv2(map_jacobian(Xe, dN))
            step = np.einsum("adk,dk->ak", Di, t - x)
            rl = rl + step
            if np.max(np.abs(step)) < 1e-15:
                break
        r[:, live] = rl
        outside = np.where(near.ravel(), _outside(r), np.inf).reshape(-1, k)
        best = np.argmin(outside, axis=1)
        sel = np.arange(todo.size) * k + best
        elem[todo], ref[:, todo] = E[sel], r[:, sel]
    return elem, ref


NEWTON_REACH = 0.5      # reference-coordinate distance of a point from a straight candidate worth a Newton solve


def _outside(r):
    """How far reference points (ξ, η) (2, k) lie outside the reference triangle (0 inside)."""
    return np.maximum.reduce([-r[0], -r[1], r[0] + r[1] - 1.0, np.zeros(r.shape[1])])


def _barycentric(V, P):
    """(ξ, η) of points P (2, k) in straight triangles V (2, 3, k)."""
    a, b = V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]
    d = P - V[:, 0]
    det = a[0] * b[1] - a[1] * b[0]
    return np.vstack([(d[0] * b[1] - d[1] * b[0]) / det, (a[0] * d[1] - a[1] * d[0]) / det])


# ---- higher-order (P3, P4) isoparametric geometry --------------------------------------------
def _lagrange_element(k):
    from skfem import ElementTriP1, ElementTriP2, ElementTriP3, ElementTriP4
    return {1: ElementTriP1, 2: ElementTriP2, 3: ElementTriP3, 4: ElementTriP4}[k]()


def lagrange_shape(k, xi, eta):
    """P_k Lagrange shape functions (nloc, ...) in scikit-fem's order and their reference
    derivatives (2, nloc, ...), at reference points (ξ, η) (any equal shapes)."""
    if k == 2:
        return p2_shape(xi, eta)
    xi, eta = np.broadcast_arrays(np.asarray(xi, dtype=float), np.asarray(eta, dtype=float))
    powers, Vinv = _lagrange_coefficients(k)
    x, y = xi.ravel(), eta.ravel()
    M, G = _monomials(x, y, powers)                                       # (m, nloc), (m, 2, nloc)
    M = M.T
    N = Vinv.T @ M
    d = np.stack([Vinv.T @ G[:, 0].T, Vinv.T @ G[:, 1].T])
    return N.reshape((-1,) + xi.shape), d.reshape((2, -1) + xi.shape)


def _power_table(x, k):
    """x^0 … x^k along a new last axis (repeated products)."""
    out = np.empty(np.shape(x) + (k + 1,))
    out[..., 0] = 1.0
    for a in range(1, k + 1):
        out[..., a] = out[..., a - 1] * x
    return out


def monomials(xi, eta, powers):
    """The monomials ξ^a η^b for (a, b) in ``powers`` at (ξ, η): shape xi.shape + (ncoef,)."""
    return _monomials(xi, eta, powers, values=True, grads=False)[0]


def grad_monomials(xi, eta, powers):
    """(∂ξ, ∂η) of :func:`monomials`: shape xi.shape + (2, ncoef)."""
    return _monomials(xi, eta, powers, values=False, grads=True)[1]


def _monomials(xi, eta, powers, values=True, grads=True):
    """(monomials, their gradients) from one pair of power tables (either None when not asked)."""
    a, b = np.asarray(powers).T
    k = int(max(a.max(), b.max()))
    px, py = _power_table(xi, k), _power_table(eta, k)
    M = px[..., a] * py[..., b] if values else None
    G = None
    if grads:
        dx = a * px[..., np.maximum(a - 1, 0)] * py[..., b]
        dy = b * px[..., a] * py[..., np.maximum(b - 1, 0)]
        G = np.stack([dx, dy], axis=-2)
    return M, G


@functools.lru_cache(maxsize=None)
def _lagrange_coefficients(k):
    """Monomial powers (nloc, 2) of degree ≤ k and the inverse Vandermonde at scikit-fem's P_k nodes:
    the Lagrange shape functions are Vinvᵀ · monomials (checked against scikit-fem's in tests)."""
    powers = np.array([(a, n - a) for n in range(k + 1) for a in range(n, -1, -1)])
    nodes = np.asarray(_lagrange_element(k).doflocs, dtype=float)
    V = nodes[:, 0:1] ** powers[None, :, 0] * nodes[:, 1:2] ** powers[None, :, 1]      # V[l, c]
    return powers, np.linalg.inv(V)


def _line_lagrange(k):
    """The P_k Lagrange element of a facet in scikit-fem's facet-dof order (vertices 0, 1, then the
    nodes j/k, j = 1 … k − 1, from the lower to the higher vertex): the boundary element of the
    isoparametric P_k maps (scikit-fem has none above P2)."""
    from skfem.element.element_h1 import ElementH1
    from skfem.refdom import RefLine
    nodes = np.array([0.0, 1.0] + [j / k for j in range(1, k)])

    class ElementLineLagrange(ElementH1):
        nodal_dofs = 1
        interior_dofs = k - 1
        maxdeg = k
        dofnames = ["u"] * k
        doflocs = nodes[:, None]
        refdom = RefLine

        def lbasis(self, X, i):
            x = X[0]
            phi, dphi = np.ones_like(x), np.zeros_like(x)
            for j, xj in enumerate(nodes):
                if j == i:
                    continue
                f = (x - xj) / (nodes[i] - xj)
                dphi = dphi * f + phi / (nodes[i] - xj)
                phi = phi * f
            return phi, np.array([dphi])

    return ElementLineLagrange


def _ancestry(mesh):
    """For every element of a nested level: its level-0 ancestor and the ancestor's reference
    coordinates of its three vertices (in its own sorted order), (anc (nel,), R (3, 2, nel)), and the
    level-0 mesh. Follows the refinement parents (children c·nel + e of parent e, see refined())."""
    chain = [mesh]
    while chain[-1].level > 0:
        par = chain[-1]._cache.get("parent")
        if par is None:
            raise Unsupported("higher-order geometry needs a nested mesh (meridian_mesh levels)")
        chain.append(par)
    base = chain[-1]
    anc = np.arange(base.nel)
    R = np.broadcast_to(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])[:, :, None], (3, 2, base.nel)).copy()
    children = [(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)]
    for par, child in zip(chain[::-1][:-1], chain[::-1][1:]):
        nv, nel = par.p.shape[1], par.nel
        locg = np.vstack([par.t, nv + par.t2f])                           # (6, nel) global ids
        R6 = np.concatenate([R, 0.5 * (R[[0, 1, 0]] + R[[1, 2, 2]])], axis=0)   # (6, 2, nel)
        Rn, An = [], []
        for c, ch in enumerate(children):
            ids = locg[list(ch)]
            perm = np.argsort(ids, axis=0, kind="stable")
            if not np.array_equal(np.take_along_axis(ids, perm, 0), child.t[:, c * nel:(c + 1) * nel]):
                raise MeshError("refinement order changed: the children are not c·nel + e")
            Rn.append(np.take_along_axis(R6[list(ch)], perm[:, None, :], 0))
            An.append(anc)
        R, anc = np.concatenate(Rn, axis=2), np.concatenate(An)
    return anc, R, base


def _blended_map(base, anc, xi, eta):
    """The exact curved map of the level-0 elements ``anc`` at their reference points (ξ, η) (k,):
    the affine map plus, for each edge (a, b) on a circle, λ_a λ_b ψ((1 + λ_b − λ_a)/2), where
    ψ(s) = φ(s)/(s(1 − s)) and φ(s) is the arc's offset from its chord at the angle parameter s.
    On the curved edge it is the arc, on the other two edges it vanishes (so it conforms with
    straight neighbours), and it is smooth (a polynomial blend, no vertex singularity)."""
    V = base.p[:, base.t[:, anc]]                                         # (2, 3, k)
    lam = np.stack([1.0 - xi - eta, xi, eta])                             # (3, k)
    x = np.einsum("dvk,vk->dk", V, lam)
    fc = base.facet_curve[base.t2f[:, anc]]                               # (3 edges, k)
    for slot, (a, b) in enumerate(((0, 1), (1, 2), (0, 2))):
        for c in np.unique(fc[slot]):
            if c < 0 or base.curves[c].r == 0.0:
                continue
            sel = np.flatnonzero(fc[slot] == c)
            la, lb = lam[a, sel], lam[b, sel]
            w = la * lb
            on = w > 0.0
            if not np.any(on):
                continue
            sel, la, lb, w = sel[on], la[on], lb[on], w[on]
            circ = base.curves[c]
            A, B = V[:, a, sel], V[:, b, sel]
            ta, tb = np.arctan2(A[0], A[1] - circ.zc), np.arctan2(B[0], B[1] - circ.zc)
            s = 0.5 * (1.0 + lb - la)
            th = ta + s * (tb - ta)
            arc = np.stack([circ.r * np.sin(th), circ.zc + circ.r * np.cos(th)])
            phi = arc - (1.0 - s) * A - s * B
            x[:, sel] += w * phi / (s * (1.0 - s))
    return x


def high_order_geometry(mesh, k):
    """The P_k (k = 3, 4) isoparametric geometry of a nested meridian mesh: node positions
    ``doflocs`` (2, nd) in scikit-fem's dof order for ElementTriPk (vertices first) and the
    element nodes (2, nloc, nel). Every level's element is the image of a reference sub-triangle
    under its level-0 ancestor's exact curved map (:func:`_blended_map`), interpolated at the P_k
    nodes, so nodes on the circles lie on them exactly (snapped to rounding), the levels stay
    nested away from the curves and the geometry error is O(h^{k+1}). The P2 geometry of
    :meth:`MeridianMesh.nodes` (the quadratic parents' maps) is not used. Checked: every curve node
    on its curve, the map's Jacobian of one sign with min/max ≥ 0.05 per element. Cached."""
    key = ("ho", k)
    if key in mesh._cache:
        return mesh._cache[key]
    from skfem import MeshTri1
    from skfem.assembly import Dofs
    E = _lagrange_element(k)
    anc, R, base = _ancestry(mesh)
    ref = E.doflocs                                                       # (nloc, 2)
    nl, nel = ref.shape[0], mesh.nel
    A = R[0][:, None, :] + ref[:, 0][None, :, None] * (R[1] - R[0])[:, None, :] \
        + ref[:, 1][None, :, None] * (R[2] - R[0])[:, None, :]           # (2, nloc, nel) ancestor ref coords
    X = _blended_map(base, np.tile(anc, nl), A[0].ravel(), A[1].ravel()).reshape(2, nl, nel)
    dofs = Dofs(MeshTri1(np.ascontiguousarray(mesh.p), np.ascontiguousarray(mesh.t)), E).element_dofs                 # (nloc, nel)
    nd = int(dofs.max()) + 1
    doflocs = np.zeros((2, nd))
    doflocs[:, dofs.ravel()] = X.reshape(2, -1)
    if not np.array_equal(dofs[:3], mesh.t):
        raise MeshError("P_k vertex dofs are not the vertices")
    # snap the curve nodes (rounding) and check them
    facet_dofs = Dofs(MeshTri1(np.ascontiguousarray(mesh.p), np.ascontiguousarray(mesh.t)), E).facet_dofs               # (k − 1, nf)
    f = mesh.facets
    off = 0.0
    for c in np.unique(mesh.facet_curve[mesh.facet_curve >= 0]):
        sel = mesh.facet_curve == c
        ids = np.unique(np.concatenate([f[:, sel].ravel(), facet_dofs[:, sel].ravel()]))
        off = max(off, float(np.max(mesh.curves[c].distance(doflocs[:, ids]))))
        doflocs[:, ids] = mesh.curves[c].snap(doflocs[:, ids])
    if off > 1e-12:
        raise MeshError(f"P{k} curve nodes off their curve by {off:.2e}")
    Xe = doflocs[:, dofs]
    pts = np.array([[0, 1, 0, .5, .5, 0, 1 / 3, .1, .8, .1], [0, 0, 1, 0, .5, .5, 1 / 3, .1, .1, .8]])
    _, dN = lagrange_shape(k, pts[0], pts[1])                             # (2, nloc, q)
    D = np.einsum("ale,blq->eqab", Xe, dN)
    J = D[..., 0, 0] * D[..., 1, 1] - D[..., 0, 1] * D[..., 1, 0]
    sgn = np.sign(J[:, 6:7])
    ratio = np.min(J * sgn, axis=1) / np.max(J * sgn, axis=1)
    if np.any(ratio < 0.05):
        raise MeshError(f"P{k} geometry: inverted or degenerate elements (worst Jacobian ratio {ratio.min():.3g})")
    mesh._cache[key] = (doflocs, Xe)
    return mesh._cache[key]


def skfem_high_order(mesh, k):
    """scikit-fem's isoparametric P_k mesh (k = 3, 4) of :func:`high_order_geometry`, with the
    boundaries "outer", "axis" and a subdomain per region."""
    key = ("skfem-ho", k)
    if key not in mesh._cache:
        from dataclasses import dataclass
        from typing import Type
        from skfem import MeshTri2
        from skfem.element import Element
        doflocs, _ = high_order_geometry(mesh, k)
        line = _line_lagrange(k)
        elem_type = type(_lagrange_element(k))

        @dataclass(repr=False)
        class MeshTriK(MeshTri2):
            elem: Type[Element] = elem_type

            @property
            def bndelem(self):
                return line()

        m = MeshTriK(np.ascontiguousarray(doflocs), np.ascontiguousarray(mesh.t, dtype=np.int32), sort_t=False)
        m = m.with_boundaries({"outer": mesh.facets_on(OUTER), "axis": mesh.facets_on(AXIS)})
        m = m.with_subdomains({nm: np.flatnonzero(mesh.region == i) for i, nm in enumerate(mesh.region_names)})
        mesh._cache[key] = m
    return mesh._cache[key]
