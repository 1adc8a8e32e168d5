"""Compiled line-crossing kernel for 3-D surfaces (numba, ``cache=True``, ``nogil``).

The line is the meet of two planes; a span patch survives only if its box
meets the segment (slab test) and its control net straddles both planes and
overlaps the segment's extent (strong convex hull). Surviving patches are
converted to Bezier form and subdivided, with the same culling, to small
leaves, each refined by Newton on S(u, v) = O + s d. Inputs are assumed
validated by ``_intersect``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.forms._isect_kernels import LINE_TOL_REL, _dedupe_rows, _split
from visurf.forms._kernels import surface_ders2_into, surface_work_size
from visurf.typing import FloatArray

#: Subdivision depth of a surface Bezier patch (per direction) before Newton takes over.
SURFACE_LEAF_DEPTH = 2
#: Span patches per side of the groups whose boxes are tested first.
GROUP = 4
#: Newton iterations for a surface crossing.
SURFACE_NEWTON_ITERS = 30


@njit(cache=True, nogil=True)
def _patch_straddles(
    net: FloatArray,
    origin: FloatArray,
    n1: FloatArray,
    n2: FloatArray,
    direction: FloatArray,
    s_max: float,
    tol: float,
    tol_s: float,
) -> bool:
    """Whether a homogeneous net's hull may meet the segment (both planes, s-range)."""
    inv_l2 = 1.0 / (direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2)
    pos1 = neg1 = pos2 = neg2 = below = above = False
    for i in range(net.shape[0]):
        for j in range(net.shape[1]):
            inv_w = 1.0 / net[i, j, 3]
            x = net[i, j, 0] * inv_w - origin[0]
            y = net[i, j, 1] * inv_w - origin[1]
            z = net[i, j, 2] * inv_w - origin[2]
            f1 = n1[0] * x + n1[1] * y + n1[2] * z
            f2 = n2[0] * x + n2[1] * y + n2[2] * z
            s = (direction[0] * x + direction[1] * y + direction[2] * z) * inv_l2
            pos1 = pos1 or f1 >= -tol
            neg1 = neg1 or f1 <= tol
            pos2 = pos2 or f2 >= -tol
            neg2 = neg2 or f2 <= tol
            below = below or s <= s_max + tol_s
            above = above or s >= -tol_s
    return pos1 and neg1 and pos2 and neg2 and below and above


@njit(cache=True, nogil=True)
def _segment_meets_box(
    box: FloatArray,
    origin: FloatArray,
    direction: FloatArray,
    inv_direction: FloatArray,
    s_max: float,
    tol: float,
) -> bool:
    """Slab test: does O + s d, 0 <= s <= s_max, meet the box grown by ``tol``?

    ``inv_direction`` holds 1 / d per axis (unused where d is 0).
    """
    lo = 0.0
    hi = s_max
    for c in range(3):
        b0 = box[c] - tol
        b1 = box[3 + c] + tol
        if direction[c] == 0.0:
            if origin[c] < b0 or origin[c] > b1:
                return False
            continue
        t0 = (b0 - origin[c]) * inv_direction[c]
        t1 = (b1 - origin[c]) * inv_direction[c]
        if t0 > t1:
            t0, t1 = t1, t0
        lo = max(lo, t0)
        hi = min(hi, t1)
        if lo > hi:
            return False
    return True


@njit(cache=True, nogil=True)
def _split_patch(
    net: FloatArray, axis: int, left: FloatArray, right: FloatArray, scratch: FloatArray
) -> None:
    """de Casteljau split of a Bezier patch at 1/2 along ``axis`` (0 = u, 1 = v).

    ``scratch`` has shape (4, max(p, q) + 1).
    """
    mu, mv, dh = net.shape
    if axis == 0:
        row = scratch[0, :mu]
        lo = scratch[1, :mu]
        hi = scratch[2, :mu]
        b = scratch[3, :mu]
        for j in range(mv):
            for c in range(dh):
                for i in range(mu):
                    row[i] = net[i, j, c]
                _split(row, lo, hi, b)
                for i in range(mu):
                    left[i, j, c] = lo[i]
                    right[i, j, c] = hi[i]
    else:
        col = scratch[0, :mv]
        lo = scratch[1, :mv]
        hi = scratch[2, :mv]
        b = scratch[3, :mv]
        for i in range(mu):
            for c in range(dh):
                for j in range(mv):
                    col[j] = net[i, j, c]
                _split(col, lo, hi, b)
                for j in range(mv):
                    left[i, j, c] = lo[j]
                    right[i, j, c] = hi[j]


@njit(cache=True, nogil=True)
def _det3(a: FloatArray, col: int, rhs: FloatArray) -> float:
    """Determinant of ``a`` (3x3) with column ``col`` replaced by ``rhs`` (col = -1: none)."""
    m00 = rhs[0] if col == 0 else a[0, 0]
    m10 = rhs[1] if col == 0 else a[1, 0]
    m20 = rhs[2] if col == 0 else a[2, 0]
    m01 = rhs[0] if col == 1 else a[0, 1]
    m11 = rhs[1] if col == 1 else a[1, 1]
    m21 = rhs[2] if col == 1 else a[2, 1]
    m02 = rhs[0] if col == 2 else a[0, 2]
    m12 = rhs[1] if col == 2 else a[1, 2]
    m22 = rhs[2] if col == 2 else a[2, 2]
    return (
        m00 * (m11 * m22 - m12 * m21)
        - m01 * (m10 * m22 - m12 * m20)
        + m02 * (m10 * m21 - m11 * m20)
    )


@njit(cache=True, nogil=True)
def _solve3(m: FloatArray, rhs: FloatArray, out: FloatArray) -> bool:
    """Solve the 3x3 system m x = rhs by Cramer's rule; False if singular."""
    det = _det3(m, -1, rhs)
    scale = np.abs(m).max()
    if abs(det) <= 1e-14 * scale * scale * scale:
        return False
    for k in range(3):
        out[k] = _det3(m, k, rhs) / det
    return True


@njit(cache=True, nogil=True)
def _surface_newton_line(
    box: FloatArray,
    domain: FloatArray,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    origin: FloatArray,
    direction: FloatArray,
    tol: float,
    result: FloatArray,
    ders: FloatArray,
    jac: FloatArray,
    work: FloatArray,
) -> bool:
    """Newton on S(u, v) - O - s d = 0 from the centre of ``box`` (u0, u1, v0, v1).

    Returns True (with u, v, s, x, y, z in ``result``) for a root inside the box.
    ``ders`` (6, 3), ``jac`` (5, 3) and ``work`` (:func:`surface_work_size`) are scratch.
    """
    rhs = jac[3]
    step = jac[4]
    u = 0.5 * (box[0] + box[1])
    v = 0.5 * (box[2] + box[3])
    surface_ders2_into(u, v, degree_u, degree_v, knots_u, knots_v, cpw, rational, ders, work)
    l2 = direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2
    s = 0.0
    for c in range(3):
        s += (ders[0, c] - origin[c]) * direction[c]
    s /= l2
    converged = False
    for _ in range(SURFACE_NEWTON_ITERS):
        err = 0.0
        for c in range(3):
            rhs[c] = -(ders[0, c] - origin[c] - s * direction[c])
            err = max(err, abs(rhs[c]))
            jac[c, 0] = ders[1, c]
            jac[c, 1] = ders[2, c]
            jac[c, 2] = -direction[c]
        if err <= tol:
            converged = True
            break
        if not _solve3(jac[:3], rhs, step):
            break
        u = min(max(u + step[0], domain[0]), domain[1])
        v = min(max(v + step[1], domain[2]), domain[3])
        s += step[2]
        # a root this far outside the leaf belongs to (and is found by) another leaf
        wu = box[1] - box[0]
        wv = box[3] - box[2]
        if u < box[0] - wu or u > box[1] + wu or v < box[2] - wv or v > box[3] + wv:
            return False
        surface_ders2_into(u, v, degree_u, degree_v, knots_u, knots_v, cpw, rational, ders, work)
    if not converged:
        return False
    du = 1e-9 * (box[1] - box[0])
    dv = 1e-9 * (box[3] - box[2])
    if u < box[0] - du or u > box[1] + du or v < box[2] - dv or v > box[3] + dv:
        return False
    result[0] = u
    result[1] = v
    result[2] = s
    result[3] = ders[0, 0]
    result[4] = ders[0, 1]
    result[5] = ders[0, 2]
    return True


@njit(cache=True, nogil=True)
def surface_line_crossings(
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    origin: FloatArray,
    direction: FloatArray,
    s_max: float,
    boxes_in: FloatArray,
    groups: FloatArray,
    bounds: FloatArray,
    ops_u: FloatArray,
    ops_v: FloatArray,
    out: FloatArray,
) -> int:
    """Crossings of a 3-D surface with the line O + s d, 0 <= s <= s_max.

    Args:
        cpw: homogeneous control net, shape (n_u, n_v, 4).
        boxes_in: bounding boxes of each span patch's control points, shape
            (n_u - p, n_v - q, 6) as (min xyz, max xyz), indexed by
            (span_u - p, span_v - q); a slab test against them culls first.
        groups: boxes of GROUP x GROUP blocks of those, shape
            (ceil((n_u - p) / GROUP), ceil((n_v - q) / GROUP), 6).
        bounds: the box of the whole control net, shape (6,).
        ops_u, ops_v: Bezier extraction operators per span in u and v.
        origin, direction: O and d, shape (3,); s is measured in units of |d|.
        s_max: 1 for a segment (d = end - start), inf for a ray.
        out: shape (cap, 6), rows (u, v, s, x, y, z), filled sorted by s with
            duplicates removed.

    Returns:
        The number of crossings written (capped by ``out``'s length).
    """
    p = degree_u
    q = degree_v
    n_u, n_v = cpw.shape[0], cpw.shape[1]
    length = np.sqrt(direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2)
    dhat = direction / length
    # two unit normals of planes meeting in the line
    k = (
        0
        if abs(dhat[0]) <= abs(dhat[1]) and abs(dhat[0]) <= abs(dhat[2])
        else (1 if abs(dhat[1]) <= abs(dhat[2]) else 2)
    )
    axis = np.zeros(3)
    axis[k] = 1.0
    n1 = np.cross(dhat, axis)
    n1 /= np.sqrt(n1[0] ** 2 + n1[1] ** 2 + n1[2] ** 2)
    n2 = np.cross(dhat, n1)
    # size: farthest corner of the whole control net's box from the origin
    size = 0.0
    for corner in range(8):
        d2 = 0.0
        for c in range(3):
            x = (bounds[3 + c] if (corner >> c) & 1 else bounds[c]) - origin[c]
            d2 += x * x
        size = max(size, np.sqrt(d2))
    inv_direction = np.zeros(3)
    for c in range(3):
        if direction[c] != 0.0:
            inv_direction[c] = 1.0 / direction[c]
    tol = LINE_TOL_REL * max(size, 1e-300)
    tol_s = tol / length
    newton_tol = 1e-10 * max(size, 1e-300)
    domain = np.array([knots_u[p], knots_u[n_u], knots_v[q], knots_v[n_v]])
    cap = 4 * SURFACE_LEAF_DEPTH + 8
    stack = np.empty((cap, p + 1, q + 1, 4))
    boxes = np.empty((cap, 4))
    depth = np.empty(cap, dtype=np.int64)
    tmp = np.empty((p + 1, q + 1, 4))
    result = np.empty(6)
    ders = np.empty((6, 3))
    jac = np.empty((5, 3))
    work = np.empty(surface_work_size(p, q, 4))
    split_scratch = np.empty((4, max(p, q) + 1))
    box = np.empty(4)
    net = np.empty((p + 1, q + 1, 4))
    count = 0
    ngu, ngv = groups.shape[0], groups.shape[1]
    for gu in range(ngu):
        for gv in range(ngv):
            # a group of GROUP x GROUP span patches is skipped with one slab test
            if not _segment_meets_box(groups[gu, gv], origin, direction, inv_direction, s_max, tol):
                continue
            for su in range(p + gu * GROUP, min(p + (gu + 1) * GROUP, n_u)):
                if not knots_u[su] < knots_u[su + 1]:
                    continue
                for sv in range(q + gv * GROUP, min(q + (gv + 1) * GROUP, n_v)):
                    if not knots_v[sv] < knots_v[sv + 1]:
                        continue
                    if not _segment_meets_box(
                        boxes_in[su - p, sv - q], origin, direction, inv_direction, s_max, tol
                    ):
                        continue
                    local = cpw[su - p : su + 1, sv - q : sv + 1]
                    if not _patch_straddles(local, origin, n1, n2, direction, s_max, tol, tol_s):
                        continue
                    # Bezier form of the span patch: Ou @ local @ Ov^T per coordinate
                    opu = ops_u[su - p]
                    opv = ops_v[sv - q]
                    for k in range(p + 1):
                        for j in range(q + 1):
                            for c in range(4):
                                acc = 0.0
                                for i in range(p + 1):
                                    acc += opu[k, i] * local[i, j, c]
                                tmp[k, j, c] = acc
                    for k in range(p + 1):
                        for m in range(q + 1):
                            for c in range(4):
                                acc = 0.0
                                for j in range(q + 1):
                                    acc += opv[m, j] * tmp[k, j, c]
                                stack[0, k, m, c] = acc
                    boxes[0, 0] = knots_u[su]
                    boxes[0, 1] = knots_u[su + 1]
                    boxes[0, 2] = knots_v[sv]
                    boxes[0, 3] = knots_v[sv + 1]
                    depth[0] = 0
                    top = 1
                    while top > 0:
                        top -= 1
                        if depth[top] > 0 and not _patch_straddles(
                            stack[top], origin, n1, n2, direction, s_max, tol, tol_s
                        ):
                            continue
                        box[:] = boxes[top]
                        if depth[top] >= 2 * SURFACE_LEAF_DEPTH or top + 2 > cap:
                            found = count < out.shape[0] and _surface_newton_line(
                                box, domain, p, q, knots_u, knots_v, cpw, rational, origin,
                                direction, newton_tol, result, ders, jac, work,
                            )  # fmt: skip
                            if found and -tol_s <= result[2] <= s_max + tol_s:
                                out[count, :] = result
                                out[count, 2] = min(max(result[2], 0.0), s_max)
                                count += 1
                            continue
                        net[:] = stack[top]
                        axis_split = depth[top] % 2
                        d_next = depth[top] + 1
                        _split_patch(net, axis_split, stack[top + 1], stack[top], split_scratch)
                        if axis_split == 0:
                            mid = 0.5 * (box[0] + box[1])
                            boxes[top, 0] = mid
                            boxes[top, 1] = box[1]
                            boxes[top + 1, 0] = box[0]
                            boxes[top + 1, 1] = mid
                            boxes[top, 2:] = box[2:]
                            boxes[top + 1, 2:] = box[2:]
                        else:
                            mid = 0.5 * (box[2] + box[3])
                            boxes[top, :2] = box[:2]
                            boxes[top + 1, :2] = box[:2]
                            boxes[top, 2] = mid
                            boxes[top, 3] = box[3]
                            boxes[top + 1, 2] = box[2]
                            boxes[top + 1, 3] = mid
                        depth[top] = d_next
                        depth[top + 1] = d_next
                        top += 2
    return _dedupe_rows(out, count, 2, 3, 1e-9 * max(size, 1e-300))
