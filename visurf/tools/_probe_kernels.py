"""Compiled surface probing for the tool faces (numba, ``cache=True``, ``nogil``).

A probe is a point ``(px, py)`` in the tool plane; solving it finds the
surface point whose in-plane tool coordinates are ``(px, py)`` (a 2x2 Newton
on ``S``, ``S_u``, ``S_v`` from :func:`visurf.forms.lowlevel.surface_ders1`),
its height along the tool axis and its unit normal. Grids are solved in snake
order so each probe starts from its neighbour's solution; a probe without one
starts from the Greville parameters of the control point nearest to it in the
tool plane. Inputs are assumed validated by the callers in ``_collide``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from visurf.forms.lowlevel import surface_ders1
from visurf.typing import FloatArray


@njit(cache=True, nogil=True)
def _along(
    axes: FloatArray, row: int, point: FloatArray, origin: FloatArray, start: float
) -> float:
    """``start + axes[row] . (point - origin)``: a world point's coordinate along a tool axis."""
    s = start
    for c in range(3):
        s += axes[row, c] * (point[c] - origin[c])
    return s


@njit(cache=True, nogil=True)
def _plane_jacobian(ders: FloatArray, axes: FloatArray) -> tuple[float, float, float, float]:
    """``(a11, a12, a21, a22)``: d(x, y)/d(u, v) in the tool plane from S_u, S_v (rows 1, 2)."""
    a11 = 0.0
    a12 = 0.0
    a21 = 0.0
    a22 = 0.0
    for c in range(3):
        a11 += axes[0, c] * ders[1, c]
        a12 += axes[0, c] * ders[2, c]
        a21 += axes[1, c] * ders[1, c]
        a22 += axes[1, c] * ders[2, c]
    return a11, a12, a21, a22


@njit(cache=True, nogil=True)
def _net_seed(
    cpw: FloatArray,
    ku: FloatArray,
    kv: FloatArray,
    p: int,
    q: int,
    rational: bool,
    origin: FloatArray,
    axes: FloatArray,
    px: float,
    py: float,
) -> tuple[float, float]:
    """Greville (u, v) of the control point nearest to probe (px, py) in the tool plane."""
    n_u = cpw.shape[0]
    n_v = cpw.shape[1]
    best = np.inf
    bi = 0
    bj = 0
    for i in range(n_u):
        for j in range(n_v):
            w = cpw[i, j, 3] if rational else 1.0
            dx = 0.0
            dy = 0.0
            for c in range(3):
                d = cpw[i, j, c] / w - origin[c]
                dx += axes[0, c] * d
                dy += axes[1, c] * d
            dist = (dx - px) ** 2 + (dy - py) ** 2
            if dist < best:
                best = dist
                bi = i
                bj = j
    gu = 0.0
    for k in range(1, p + 1):
        gu += ku[bi + k]
    gv = 0.0
    for k in range(1, q + 1):
        gv += kv[bj + k]
    return gu / p, gv / q


@njit(cache=True, nogil=True)
def _solve_probe(
    cpw: FloatArray,
    ku: FloatArray,
    kv: FloatArray,
    p: int,
    q: int,
    rational: bool,
    origin: FloatArray,
    axes: FloatArray,
    px: float,
    py: float,
    u: float,
    v: float,
    accept: float,
    max_iter: int,
    ders: FloatArray,
    out: FloatArray,
) -> bool:
    """Newton for S(u, v) with tool-plane coordinates (px, py); fills out = (u, v, x, y, z, nx, ny, nz)."""
    n_u = cpw.shape[0]
    n_v = cpw.shape[1]
    u0 = ku[p]
    u1 = ku[n_u]
    v0 = kv[q]
    v1 = kv[n_v]
    res = np.inf
    for _ in range(max_iter):
        surface_ders1(u, v, p, q, ku, kv, cpw, rational, ders)
        rx = _along(axes, 0, ders[0], origin, -px)
        ry = _along(axes, 1, ders[0], origin, -py)
        a11, a12, a21, a22 = _plane_jacobian(ders, axes)
        res = math.sqrt(rx * rx + ry * ry)
        if res <= 0.01 * accept:
            break
        det = a11 * a22 - a12 * a21
        if det == 0.0 or not math.isfinite(det):
            return False
        du = (a22 * rx - a12 * ry) / det
        dv = (a11 * ry - a21 * rx) / det
        nu = min(max(u - du, u0), u1)
        nv = min(max(v - dv, v0), v1)
        if nu == u and nv == v:
            break
        u = nu
        v = nv
    else:
        surface_ders1(u, v, p, q, ku, kv, cpw, rational, ders)
        rx = _along(axes, 0, ders[0], origin, -px)
        ry = _along(axes, 1, ders[0], origin, -py)
        res = math.sqrt(rx * rx + ry * ry)
    if not res <= accept:
        return False
    z = _along(axes, 2, ders[0], origin, 0.0)
    nx = ders[1, 1] * ders[2, 2] - ders[1, 2] * ders[2, 1]
    ny = ders[1, 2] * ders[2, 0] - ders[1, 0] * ders[2, 2]
    nz = ders[1, 0] * ders[2, 1] - ders[1, 1] * ders[2, 0]
    length = math.sqrt(nx * nx + ny * ny + nz * nz)
    if length == 0.0:
        nx, ny, nz, length = axes[2, 0], axes[2, 1], axes[2, 2], 1.0
    if nx * axes[2, 0] + ny * axes[2, 1] + nz * axes[2, 2] < 0.0:
        length = -length
    out[0] = u
    out[1] = v
    out[2] = px
    out[3] = py
    out[4] = z
    out[5] = nx / length
    out[6] = ny / length
    out[7] = nz / length
    return True


@njit(cache=True, nogil=True)
def probe_grid(
    cpw: FloatArray,
    ku: FloatArray,
    kv: FloatArray,
    p: int,
    q: int,
    rational: bool,
    origin: FloatArray,
    axes: FloatArray,
    xs: FloatArray,
    ys: FloatArray,
    accept: float,
    max_iter: int,
    seed: FloatArray,
    out: FloatArray,
    ok: np.ndarray,
) -> None:
    """Probe the surface under a grid of tool-plane points (snake order, continuation seeds).

    Args:
        cpw: homogeneous control net (n_u, n_v, 4).
        origin: tool origin (3,); axes: tool axes as rows (3, 3).
        xs, ys: probe coordinates along local x and y.
        seed: (u, v) to start the first probe from; NaN to seed from the control net.
        out: (len(xs), len(ys), 8) filled with (u, v, x, y, z, n) per probe.
        ok: (len(xs), len(ys)) bool, whether the probe found the surface.
    """
    ders = np.empty((3, 3))
    have = False
    u = 0.0
    v = 0.0
    last_x = 0.0
    last_y = 0.0
    if math.isfinite(seed[0]) and math.isfinite(seed[1]):
        surface_ders1(seed[0], seed[1], p, q, ku, kv, cpw, rational, ders)
        have = True
        u = seed[0]
        v = seed[1]
        last_x = _along(axes, 0, ders[0], origin, 0.0)
        last_y = _along(axes, 1, ders[0], origin, 0.0)
    for a in range(xs.shape[0]):
        for k in range(ys.shape[0]):
            b = k if a % 2 == 0 else ys.shape[0] - 1 - k
            found = False
            if have:
                # first-order prediction from the neighbour: (u, v) += J^-1 (dx, dy)
                su, sv = _predict(ders, axes, u, v, xs[a] - last_x, ys[b] - last_y)
                su = min(max(su, ku[p]), ku[cpw.shape[0]])
                sv = min(max(sv, kv[q]), kv[cpw.shape[1]])
                found = _solve_probe(
                    cpw, ku, kv, p, q, rational, origin, axes, xs[a], ys[b], su, sv,
                    accept, max_iter, ders, out[a, b],
                )  # fmt: skip
            if not found:
                su, sv = _net_seed(cpw, ku, kv, p, q, rational, origin, axes, xs[a], ys[b])
                found = _solve_probe(
                    cpw, ku, kv, p, q, rational, origin, axes, xs[a], ys[b], su, sv,
                    accept, max_iter, ders, out[a, b],
                )  # fmt: skip
            ok[a, b] = found
            have = found
            if found:
                u = out[a, b, 0]
                v = out[a, b, 1]
                last_x = xs[a]
                last_y = ys[b]


@njit(cache=True, nogil=True)
def _predict(
    ders: FloatArray, axes: FloatArray, u: float, v: float, dx: float, dy: float
) -> tuple[float, float]:
    """(u, v) moved by the inverse in-plane Jacobian at ``ders`` applied to (dx, dy)."""
    a11, a12, a21, a22 = _plane_jacobian(ders, axes)
    det = a11 * a22 - a12 * a21
    if det == 0.0 or not math.isfinite(det):
        return u, v
    return u + (a22 * dx - a12 * dy) / det, v + (a11 * dy - a21 * dx) / det
