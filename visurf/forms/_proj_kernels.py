"""Compiled point-inversion kernels (numba, ``cache=True``, ``nogil``).

Global seeding from a sampled grid, then bounded Newton. Each query point
keeps the ``MAX_SEEDS`` best discrete local minima of the sampled squared
distance as starts, runs Newton from each and keeps the best foot point, so a
query near a fold, a wave or a curve that nearly touches itself finds the
global minimum as long as the samples resolve its basin. Inputs are assumed
validated (the public functions in ``_projection`` check first). This module
holds the surface kernel and the shared pieces; curves are in
``_proj_curve_kernels``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.forms._kernels import surface_ders2_into, surface_work_size
from visurf.typing import FloatArray

#: Starts kept per query (best discrete local minima of the sampled distance).
MAX_SEEDS = 6
#: Newton iterations per start.
MAX_NEWTON = 50
#: Step halvings before a Newton step is given up as "no more decrease".
MAX_HALVINGS = 40
#: Relative parameter step below which Newton is converged. Near a minimum
#: the distance is flat to round-off over ~1e-8 of the parameter range, so
#: smaller steps only chase noise; quadratic convergence makes the point
#: after a step of this size accurate to machine precision anyway.
STEP_TOL_REL = 1e-12
#: Round-off of a distance, relative to the coordinates' size: a step whose
#: squared distance rises by less than 2 |r| times this is not rejected.
NOISE_REL = 1e-14


@njit(cache=True, nogil=True)
def _push_seed(
    seeds_d: FloatArray, seeds_a: np.ndarray, seeds_b: np.ndarray, d: float, a: int, b: int
) -> None:
    """Insert (d, a, b) into the ascending-by-d list if it beats the worst entry."""
    k = seeds_d.shape[0] - 1
    if d >= seeds_d[k]:
        return
    while k > 0 and seeds_d[k - 1] > d:
        seeds_d[k] = seeds_d[k - 1]
        seeds_a[k] = seeds_a[k - 1]
        seeds_b[k] = seeds_b[k - 1]
        k -= 1
    seeds_d[k] = d
    seeds_a[k] = a
    seeds_b[k] = b


@njit(cache=True, nogil=True)
def _size(point: FloatArray, q: FloatArray) -> float:
    """Coordinate size of a query and a form point (the scale of their round-off)."""
    a = 0.0
    b = 0.0
    for c in range(q.shape[0]):
        a += point[c] * point[c]
        b += q[c] * q[c]
    return max(np.sqrt(a), np.sqrt(b), 1e-300)


@njit(cache=True, nogil=True)
def _point_dist2(ders: FloatArray, q: FloatArray) -> float:
    """Squared distance from the point row ``ders[0]`` of a derivative block to ``q``."""
    f = 0.0
    for c in range(q.shape[0]):
        r = ders[0, c] - q[c]
        f += r * r
    return f


@njit(cache=True, nogil=True)
def _surface_newton(
    u: float,
    v: float,
    bounds: FloatArray,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    q: FloatArray,
    ders: FloatArray,
    trial: FloatArray,
    work: FloatArray,
) -> tuple[float, float, float]:
    """Bounded Newton for min |S(u, v) - q|^2; returns (u, v, squared distance).

    A parameter sitting on its bound while the gradient pushes outward is held
    there, and Newton continues in 1-D along that edge (an active set); a step
    leaving the domain is clamped onto the edge.
    """
    u0, u1, v0, v1 = bounds[0], bounds[1], bounds[2], bounds[3]
    dim = q.shape[0]
    surface_ders2_into(u, v, degree_u, degree_v, knots_u, knots_v, cpw, rational, ders, work)
    f = _point_dist2(ders, q)
    tol_u = STEP_TOL_REL * (u1 - u0)
    tol_v = STEP_TOL_REL * (v1 - v0)
    noise = 2.0 * NOISE_REL * _size(ders[0], q)
    for _ in range(MAX_NEWTON):
        gu = 0.0
        gv = 0.0
        uu = 0.0
        uv = 0.0
        vv = 0.0
        ruu = 0.0
        ruv = 0.0
        rvv = 0.0
        for c in range(dim):
            r = ders[0, c] - q[c]
            gu += ders[1, c] * r
            gv += ders[2, c] * r
            uu += ders[1, c] * ders[1, c]
            uv += ders[1, c] * ders[2, c]
            vv += ders[2, c] * ders[2, c]
            ruu += ders[3, c] * r
            ruv += ders[4, c] * r
            rvv += ders[5, c] * r
        huu = uu + ruu
        huv = uv + ruv
        hvv = vv + rvv
        hold_u = (u <= u0 and gu > 0.0) or (u >= u1 and gu < 0.0)
        hold_v = (v <= v0 and gv > 0.0) or (v >= v1 and gv < 0.0)
        du = 0.0
        dv = 0.0
        if hold_u and hold_v:
            break
        if hold_u:
            dv = -gv / hvv if hvv > 0.0 else -gv / (vv + 1e-300)
        elif hold_v:
            du = -gu / huu if huu > 0.0 else -gu / (uu + 1e-300)
        else:
            det = huu * hvv - huv * huv
            if huu > 0.0 and det > 0.0:
                du = -(hvv * gu - huv * gv) / det
                dv = -(huu * gv - huv * gu) / det
            else:
                du = -gu / (uu + 1e-300)
                dv = -gv / (vv + 1e-300)
        if du == 0.0 and dv == 0.0:
            break
        accepted = False
        un = u
        vn = v
        fn = f
        lam = 1.0
        for _ in range(MAX_HALVINGS):
            un = min(max(u + lam * du, u0), u1)
            vn = min(max(v + lam * dv, v0), v1)
            surface_ders2_into(
                un, vn, degree_u, degree_v, knots_u, knots_v, cpw, rational, trial, work
            )
            fn = _point_dist2(trial, q)
            if fn <= f + noise * np.sqrt(f):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            break
        moved_u = abs(un - u)
        moved_v = abs(vn - v)
        u = un
        v = vn
        f = fn
        ders[:, :] = trial
        if moved_u <= tol_u and moved_v <= tol_v:
            break
    return u, v, f


@njit(cache=True, nogil=True)
def _cell_diagonal(grid: FloatArray, i: int, j: int) -> float:
    """Longer diagonal of sample cell (i, j) (samples i..i+1 by j..j+1)."""
    a = 0.0
    b = 0.0
    for c in range(grid.shape[2]):
        a += (grid[i + 1, j + 1, c] - grid[i, j, c]) ** 2
        b += (grid[i + 1, j, c] - grid[i, j + 1, c]) ** 2
    return np.sqrt(max(a, b))


@njit(cache=True, nogil=True)
def block_spheres(grid: FloatArray, block: int, centres: FloatArray, radii: FloatArray) -> float:
    """Bounding spheres of the sample grid's ``block`` x ``block`` tiles.

    Each radius is grown by the tile's reach: the longest diagonal of the
    cells touching the tile (a surface point there lies within about that of
    a sample).

    Args:
        grid: samples, shape (M_u, M_v, dim).
        centres: filled, shape (B_u, B_v, dim).
        radii: filled, shape (B_u, B_v).

    Returns:
        The longest cell diagonal of the whole grid (the global reach).
    """
    mu, mv, dim = grid.shape
    nbu, nbv = radii.shape
    reach_all = 0.0
    for bi in range(nbu):
        for bj in range(nbv):
            i0 = bi * block
            j0 = bj * block
            i1 = min(i0 + block, mu)
            j1 = min(j0 + block, mv)
            for c in range(dim):
                lo = np.inf
                hi = -np.inf
                for i in range(i0, i1):
                    for j in range(j0, j1):
                        lo = min(lo, grid[i, j, c])
                        hi = max(hi, grid[i, j, c])
                centres[bi, bj, c] = 0.5 * (lo + hi)
            rad = 0.0
            for i in range(i0, i1):
                for j in range(j0, j1):
                    acc = 0.0
                    for c in range(dim):
                        acc += (grid[i, j, c] - centres[bi, bj, c]) ** 2
                    rad = max(rad, acc)
            reach = 0.0
            for i in range(max(i0 - 1, 0), min(i1, mu - 1)):
                for j in range(max(j0 - 1, 0), min(j1, mv - 1)):
                    reach = max(reach, _cell_diagonal(grid, i, j))
            radii[bi, bj] = np.sqrt(rad) + reach
            reach_all = max(reach_all, reach)
    return reach_all


@njit(cache=True, nogil=True)
def _scan_block(
    sample_pts: FloatArray, q: FloatArray, d2: FloatArray, i0: int, i1: int, j0: int, j1: int
) -> None:
    dim = q.shape[0]
    for i in range(i0, i1):
        for j in range(j0, j1):
            acc = 0.0
            for c in range(dim):
                r = sample_pts[i, j, c] - q[c]
                acc += r * r
            d2[i, j] = acc


@njit(cache=True, nogil=True)
def _seed_block(
    d2: FloatArray,
    scanned: np.ndarray,
    block: int,
    i0: int,
    i1: int,
    j0: int,
    j1: int,
    seeds_d: FloatArray,
    seeds_a: np.ndarray,
    seeds_b: np.ndarray,
) -> None:
    """Push the block's discrete local minima (4-neighbourhood) as seeds."""
    mu, mv = d2.shape
    for i in range(i0, i1):
        for j in range(j0, j1):
            d = d2[i, j]
            if d >= seeds_d[seeds_d.shape[0] - 1]:
                continue
            if i > 0 and scanned[(i - 1) // block, j // block] and d2[i - 1, j] < d:
                continue
            if i < mu - 1 and scanned[(i + 1) // block, j // block] and d2[i + 1, j] < d:
                continue
            if j > 0 and scanned[i // block, (j - 1) // block] and d2[i, j - 1] < d:
                continue
            if j < mv - 1 and scanned[i // block, (j + 1) // block] and d2[i, j + 1] < d:
                continue
            _push_seed(seeds_d, seeds_a, seeds_b, d, i, j)


@njit(cache=True, nogil=True)
def project_surface_points(
    queries: FloatArray,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    sample_u: FloatArray,
    sample_v: FloatArray,
    sample_pts: FloatArray,
    block: int,
    block_centres: FloatArray,
    block_radii: FloatArray,
    reach: float,
    out_uv: FloatArray,
    out_pts: FloatArray,
    out_d: FloatArray,
    out_edge: np.ndarray,
) -> None:
    """Project each row of ``queries`` (N, dim) onto the surface.

    The sample grid is split into ``block`` x ``block`` tiles with bounding
    spheres grown by the tile's own reach (how far a surface point can be from
    its nearest sample there). The likeliest tile is scanned first; its
    nearest sample bounds the minimum distance from above, and only tiles
    whose grown sphere comes that close are scanned after it, so a query near
    the surface touches a few tiles rather than the whole grid.

    Args:
        sample_u, sample_v: increasing sample parameters spanning each domain.
        sample_pts: the surface on that grid, shape (M_u, M_v, dim).
        block: samples per block side.
        block_centres: shape (B_u, B_v, dim); block_radii: shape (B_u, B_v),
            each the tile's bounding radius plus its reach.
        reach: an upper bound on how far a surface point lies from its nearest
            sample (starts that cannot beat the best foot point are skipped).
        out_uv, out_pts, out_d, out_edge: results, shapes (N, 2), (N, dim), (N,), (N,).
    """
    n_q = queries.shape[0]
    dim = queries.shape[1]
    mu = sample_u.shape[0]
    mv = sample_v.shape[0]
    nbu, nbv = block_radii.shape
    bounds = np.array([sample_u[0], sample_u[mu - 1], sample_v[0], sample_v[mv - 1]])
    d2 = np.empty((mu, mv))
    lower = np.empty((nbu, nbv))
    scanned = np.zeros((nbu, nbv), dtype=np.bool_)
    ders = np.empty((6, dim))
    trial = np.empty((6, dim))
    work = np.empty(surface_work_size(degree_u, degree_v, cpw.shape[2]))
    seeds_d = np.empty(MAX_SEEDS)
    seeds_a = np.empty(MAX_SEEDS, dtype=np.int64)
    seeds_b = np.empty(MAX_SEEDS, dtype=np.int64)
    for k in range(n_q):
        q = queries[k]
        first = 0
        for b in range(nbu * nbv):
            bi = b // nbv
            bj = b % nbv
            acc = 0.0
            for c in range(dim):
                r = block_centres[bi, bj, c] - q[c]
                acc += r * r
            lower[bi, bj] = np.sqrt(acc) - block_radii[bi, bj]
            scanned[bi, bj] = False
            if lower[bi, bj] < lower[first // nbv, first % nbv]:
                first = b
        # The likeliest tile gives a sample distance: an upper bound on the minimum.
        fi = (first // nbv) * block
        fj = (first % nbv) * block
        fi1 = min(fi + block, mu)
        fj1 = min(fj + block, mv)
        _scan_block(sample_pts, q, d2, fi, fi1, fj, fj1)
        scanned[first // nbv, first % nbv] = True
        upper = np.sqrt(d2[fi:fi1, fj:fj1].min())
        for bi in range(nbu):
            for bj in range(nbv):
                if not scanned[bi, bj] and lower[bi, bj] <= upper:
                    scanned[bi, bj] = True
                    i0 = bi * block
                    j0 = bj * block
                    _scan_block(sample_pts, q, d2, i0, min(i0 + block, mu), j0, min(j0 + block, mv))
        seeds_d[:] = np.inf
        for bi in range(nbu):
            for bj in range(nbv):
                if scanned[bi, bj]:
                    i0 = bi * block
                    j0 = bj * block
                    _seed_block(
                        d2,
                        scanned,
                        block,
                        i0,
                        min(i0 + block, mu),
                        j0,
                        min(j0 + block, mv),
                        seeds_d,
                        seeds_a,
                        seeds_b,
                    )
        best_u = sample_u[0]
        best_v = sample_v[0]
        best_f = np.inf
        for s in range(MAX_SEEDS):
            if seeds_d[s] == np.inf or np.sqrt(seeds_d[s]) > np.sqrt(best_f) + reach:
                break
            u, v, f = _surface_newton(
                sample_u[seeds_a[s]],
                sample_v[seeds_b[s]],
                bounds,
                degree_u,
                degree_v,
                knots_u,
                knots_v,
                cpw,
                rational,
                q,
                ders,
                trial,
                work,
            )
            if f < best_f:
                best_f = f
                best_u = u
                best_v = v
                out_pts[k, :] = ders[0]
        out_uv[k, 0] = best_u
        out_uv[k, 1] = best_v
        out_d[k] = np.sqrt(best_f)
        out_edge[k] = (
            best_u <= bounds[0] or best_u >= bounds[1] or best_v <= bounds[2] or best_v >= bounds[3]
        )
