"""Rhino ``.3dm`` export through rhino3dm (openNURBS): exact NURBS.

openNURBS stores a degree-p B-spline with n control points on n + p - 1
knots: the first and last knot of the textbook vector (n + p + 1 knots) never
influence the curve on its domain ``[t_p, t_n]`` and are dropped ("superfluous"
knots). This holds for clamped and unclamped vectors alike; a domain that
starts or ends on an empty span (unclamped knots only) loses the control
point that does not shape it (see :func:`active_range`). Rational control
points are stored homogeneous: ``(w x, w y, w z, w)``.
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from visurf._atomic import write_atomically
from visurf._plugins import interrupts_held
from visurf.errors import ExportError
from visurf.exports._common import active_range, check_form, points_3d
from visurf.forms import BSplineCurve, BSplineSurface

logger = logging.getLogger(__name__)

#: File version rhino3dm writes (0 = the newest it knows).
RHINO_FILE_VERSION = 0
#: Free space below which a failed .3dm write is taken for a full disk, bytes.
DISK_FULL_MARGIN_BYTES = 1 << 20


def _rhino3dm() -> Any:
    try:
        with interrupts_held():  # Ctrl-C while it loads: not a missing package
            import rhino3dm
    except ImportError as err:  # pragma: no cover - a core dependency
        raise ExportError(
            "Rhino .3dm export needs the rhino3dm package: pip install 'rhino3dm>=8.9'"
        ) from err
    return rhino3dm


def to_rhino(form: BSplineCurve | BSplineSurface) -> Any:
    """The form as a ``rhino3dm.NurbsCurve`` or ``rhino3dm.NurbsSurface`` (exact).

    Raises:
        ExportError: for control points with more than 3 coordinates.
    """
    r3 = _rhino3dm()
    form = check_form(form, what="Rhino .3dm")
    if isinstance(form, BSplineCurve):
        return _curve(r3, form)
    return _surface(r3, form)


def _curve(r3: Any, curve: BSplineCurve) -> Any:
    p, knots = curve.degree, curve.knots
    a, b = active_range(p, knots, curve.n_control)
    pts = points_3d(curve.control_points, what="Rhino .3dm")[a:b]
    w = np.ones(curve.n_control) if curve.weights is None else curve.weights
    out = r3.NurbsCurve(3, curve.is_rational, p + 1, b - a)
    for i, k in enumerate(knots[a + 1 : b + p]):
        out.Knots[i] = float(k)
    for i in range(b - a):
        wi = float(w[a + i])
        x, y, z = (float(c) * wi for c in pts[i])
        out.Points[i] = r3.Point4d(x, y, z, wi)
    _check_valid(out, "curve")
    return out


def _surface(r3: Any, surface: BSplineSurface) -> Any:
    (p, q), (ku, kv) = surface.degree, surface.knots
    a_u, b_u = active_range(p, ku, surface.shape[0])
    a_v, b_v = active_range(q, kv, surface.shape[1])
    pts = points_3d(surface.control_points, what="Rhino .3dm")[a_u:b_u, a_v:b_v]
    w = np.ones(surface.shape) if surface.weights is None else surface.weights
    w = w[a_u:b_u, a_v:b_v]
    n_u, n_v = b_u - a_u, b_v - a_v
    out = r3.NurbsSurface.Create(3, surface.is_rational, p + 1, q + 1, n_u, n_v)
    for i, k in enumerate(ku[a_u + 1 : b_u + p]):
        out.KnotsU[i] = float(k)
    for j, k in enumerate(kv[a_v + 1 : b_v + q]):
        out.KnotsV[j] = float(k)
    for i in range(n_u):
        for j in range(n_v):
            wij = float(w[i, j])
            x, y, z = (float(c) * wij for c in pts[i, j])
            out.Points[i, j] = r3.Point4d(x, y, z, wij)
    _check_valid(out, "surface")
    return out


def _check_valid(obj: Any, kind: str) -> None:
    if not obj.IsValid:
        # A form that passed ViSurf's validation should always be valid in openNURBS.
        raise ExportError(f"openNURBS rejected the exported {kind}; this is a ViSurf bug")


def write_3dm(form: BSplineCurve | BSplineSurface, path: str | os.PathLike[str]) -> Path:
    """Write ``form`` as the one object of a Rhino ``.3dm`` model (units: metres).

    Raises:
        ExportError: for an unwritable path or a form .3dm cannot hold.
    """
    r3 = _rhino3dm()
    geometry = to_rhino(form)
    model = r3.File3dm()
    model.Settings.ModelUnitSystem = r3.UnitSystem.Meters
    attributes = r3.ObjectAttributes()
    attributes.Name = "visurf-form"
    if isinstance(form, BSplineCurve):
        model.Objects.AddCurve(geometry, attributes)
    else:
        model.Objects.AddSurface(geometry, attributes)

    def write(tmp: Path) -> None:
        if not model.Write(str(tmp), RHINO_FILE_VERSION):
            # openNURBS says only "no": a disk that is (nearly) full is the likely reason
            if shutil.disk_usage(tmp.parent).free < DISK_FULL_MARGIN_BYTES:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
            raise OSError(f"rhino3dm could not write {tmp}")

    return write_atomically(path, write, what="Rhino .3dm", error=ExportError)
