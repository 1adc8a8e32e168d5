"""Compiled kernels for the deformation fast path (numba, no Python objects)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from visurf.forms.lowlevel import ders_basis, find_span
from visurf.typing import FloatArray


@njit(cache=True, nogil=True)
def differing_box(new: FloatArray, old: FloatArray) -> tuple[int, int, int, int]:
    """Bounding box ``(i0, i1, j0, j1)`` of the entries where two nets differ.

    Returns ``(0, 0, 0, 0)`` when they are equal.
    """
    n_u, n_v, dim = new.shape
    i0, i1, j0, j1 = n_u, -1, n_v, -1
    for i in range(n_u):
        for j in range(n_v):
            for d in range(dim):
                if new[i, j, d] != old[i, j, d]:
                    i0 = min(i0, i)
                    i1 = max(i1, i)
                    j0 = min(j0, j)
                    j1 = max(j1, j)
                    break
    if i1 < 0:
        return 0, 0, 0, 0
    return i0, i1 + 1, j0, j1 + 1


@njit(cache=True, nogil=True)
def push_surface_net(
    net: FloatArray,
    ku: FloatArray,
    kv: FloatArray,
    degree: tuple[int, int],
    uv: tuple[float, float],
    movable: tuple[int, int, int, int],
    target: FloatArray,
) -> bool:
    """Least-norm push of a non-rational net in place: S(u, v) lands on ``target``.

    Only control points ``[i0:i1, j0:j1]`` (``movable``) move, each by
    ``N_i(u) N_j(v) (target - S) / sum (N_i N_j)^2`` over the movable ones.

    Returns:
        False (net untouched) if no movable control point influences (u, v).
    """
    p, q = degree
    u, v = uv
    i0, i1, j0, j1 = movable
    n_u, n_v = net.shape[0], net.shape[1]
    su = find_span(u, ku, p, n_u)
    sv = find_span(v, kv, q, n_v)
    bu = np.empty((1, p + 1))
    bv = np.empty((1, q + 1))
    ders_basis(su, u, p, 0, ku, bu)
    ders_basis(sv, v, q, 0, kv, bv)
    point = np.zeros(3)
    g = 0.0
    for a in range(p + 1):
        for b in range(q + 1):
            w = bu[0, a] * bv[0, b]
            i, j = su - p + a, sv - q + b
            for d in range(3):
                point[d] += w * net[i, j, d]
            if i0 <= i < i1 and j0 <= j < j1:
                g += w * w
    if not g > 1e-28:
        return False
    for a in range(p + 1):
        for b in range(q + 1):
            i, j = su - p + a, sv - q + b
            if i0 <= i < i1 and j0 <= j < j1:
                w = bu[0, a] * bv[0, b] / g
                for d in range(3):
                    net[i, j, d] += w * (target[d] - point[d])
    return True


@njit(cache=True, nogil=True)
def grid_block(
    net: FloatArray,
    spans_u: np.ndarray,
    bu: FloatArray,
    spans_v: np.ndarray,
    bv: FloatArray,
    block: tuple[int, int, int, int],
    pts: FloatArray,
    su: FloatArray,
    sv: FloatArray,
    nrm: FloatArray,
) -> bool:
    """Evaluate points, S_u, S_v and unit normals of a polynomial net on a grid block.

    ``net`` is (n_u, n_v, 3); ``spans_*`` and ``b*`` come from
    :func:`sample_basis` for the grid's u and v samples; ``block`` is
    ``(a0, a1, b0, b1)``, the grid rows and columns to fill in ``pts``,
    ``su``, ``sv`` and ``nrm`` (all (N_u, N_v, 3)). Each sample reads only the
    (p+1)(q+1) control points over it.

    Returns:
        False if a normal in the block (nearly) vanishes (the caller then
        tessellates in full); the arrays are filled either way.
    """
    a0, a1, b0, b1 = block
    p = bu.shape[2] - 1
    q = bv.shape[2] - 1
    ok = True
    for a in range(a0, a1):
        iu = spans_u[a] - p
        for b in range(b0, b1):
            jv = spans_v[b] - q
            x0 = 0.0
            x1 = 0.0
            x2 = 0.0
            u0 = 0.0
            u1 = 0.0
            u2 = 0.0
            v0 = 0.0
            v1 = 0.0
            v2 = 0.0
            for k in range(p + 1):
                n0 = bu[a, 0, k]
                d0 = bu[a, 1, k]
                for m in range(q + 1):
                    w = bv[b, 0, m]
                    e = bv[b, 1, m]
                    c0 = net[iu + k, jv + m, 0]
                    c1 = net[iu + k, jv + m, 1]
                    c2 = net[iu + k, jv + m, 2]
                    x0 += n0 * w * c0
                    x1 += n0 * w * c1
                    x2 += n0 * w * c2
                    u0 += d0 * w * c0
                    u1 += d0 * w * c1
                    u2 += d0 * w * c2
                    v0 += n0 * e * c0
                    v1 += n0 * e * c1
                    v2 += n0 * e * c2
            pts[a, b, 0] = x0
            pts[a, b, 1] = x1
            pts[a, b, 2] = x2
            su[a, b, 0] = u0
            su[a, b, 1] = u1
            su[a, b, 2] = u2
            sv[a, b, 0] = v0
            sv[a, b, 1] = v1
            sv[a, b, 2] = v2
            cx = u1 * v2 - u2 * v1
            cy = u2 * v0 - u0 * v2
            cz = u0 * v1 - u1 * v0
            length = math.sqrt(cx * cx + cy * cy + cz * cz)
            scale = math.sqrt((u0 * u0 + u1 * u1 + u2 * u2) * (v0 * v0 + v1 * v1 + v2 * v2))
            if length <= 1e-14 * max(scale, 1e-300):
                ok = False
                length = 1.0
            nrm[a, b, 0] = cx / length
            nrm[a, b, 1] = cy / length
            nrm[a, b, 2] = cz / length
    return ok
