"""Compiled kernels for the deformation fast path (numba, no Python objects)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from visurf.forms._types import FloatArray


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
