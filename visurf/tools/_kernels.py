"""Compiled kernels for the deformation fast path (numba, no Python objects)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from visurf.forms.lowlevel import ders_basis, find_span
from visurf.typing import FloatArray


@njit(cache=True, nogil=True)
def add_block(
    pts: FloatArray,
    su: FloatArray,
    sv: FloatArray,
    nrm: FloatArray,
    bu: FloatArray,
    bv: FloatArray,
    diff: FloatArray,
    rows: tuple[int, int, int, int],
    cols: tuple[int, int, int, int],
) -> bool:
    """Add a control-net change to a grid tessellation in place and renormalise.

    ``pts``, ``su``, ``sv`` and ``nrm`` are (N_u, N_v, 3); ``bu`` (2, N_u, n_u)
    and ``bv`` (2, N_v, n_v) are the grid basis matrices and their first
    derivatives; ``diff`` (n_u, n_v, 3) is the change of the net. ``rows`` is
    ``(i0, i1, a0, a1)``: changed control rows ``i0:i1`` reach grid rows
    ``a0:a1``; ``cols`` the same along v.

    Returns:
        False if a normal in the block (nearly) vanishes (the caller then
        tessellates in full); the arrays are updated either way.
    """
    i0, i1, a0, a1 = rows
    j0, j1, b0, b1 = cols
    nj = j1 - j0
    t0 = np.empty((nj, 3))
    t1 = np.empty((nj, 3))
    ok = True
    for a in range(a0, a1):
        for jj in range(nj):
            for d in range(3):
                s0 = 0.0
                s1 = 0.0
                for i in range(i0, i1):
                    x = diff[i, j0 + jj, d]
                    s0 += bu[0, a, i] * x
                    s1 += bu[1, a, i] * x
                t0[jj, d] = s0
                t1[jj, d] = s1
        for b in range(b0, b1):
            for d in range(3):
                p = 0.0
                du = 0.0
                dv = 0.0
                for jj in range(nj):
                    w0 = bv[0, b, j0 + jj]
                    p += t0[jj, d] * w0
                    du += t1[jj, d] * w0
                    dv += t0[jj, d] * bv[1, b, j0 + jj]
                pts[a, b, d] += p
                su[a, b, d] += du
                sv[a, b, d] += dv
            ux, uy, uz = su[a, b, 0], su[a, b, 1], su[a, b, 2]
            vx, vy, vz = sv[a, b, 0], sv[a, b, 1], sv[a, b, 2]
            cx = uy * vz - uz * vy
            cy = uz * vx - ux * vz
            cz = ux * vy - uy * vx
            length = math.sqrt(cx * cx + cy * cy + cz * cz)
            scale = math.sqrt((ux * ux + uy * uy + uz * uz) * (vx * vx + vy * vy + vz * vz))
            if length <= 1e-14 * max(scale, 1e-300):
                ok = False
                length = 1.0
            nrm[a, b, 0] = cx / length
            nrm[a, b, 1] = cy / length
            nrm[a, b, 2] = cz / length
    return ok


@njit(cache=True, nogil=True)
def changed_box(new: FloatArray, old: FloatArray) -> tuple[int, int, int, int]:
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
