"""STEP export through OpenCASCADE (optional extra ``step``: ``cadquery-ocp-novtk``).

The form becomes an OpenCASCADE ``Geom_BSplineSurface`` (or curve), made
into a face (or edge) and written by ``STEPControl_Writer`` as a
``B_SPLINE_SURFACE_WITH_KNOTS`` (rational when weighted), units metres.
OpenCASCADE takes distinct knots with multiplicities, so the knot vector is
run-length encoded; a domain that starts or ends on an empty span drops the
control point that does not shape it (as for Rhino, see
:func:`~visurf.exports._common.active_range`).

Limits, stated plainly: OpenCASCADE writes reals with 12 significant digits,
so the STEP file is exact in structure (degrees, knots, weights, control
points) but its numbers are rounded at about 1e-12 relative; use .3dm or
IGES for bit-exact numbers. OpenCASCADE keeps its unit settings in
process-wide "static" parameters; they are set for the write and restored
after it, which is not thread-safe against other OpenCASCADE users in the
same process.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from visurf._atomic import write_atomically
from visurf._plugins import interrupts_held
from visurf.errors import ExportError
from visurf.exports._common import active_range, check_form, points_3d
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

INSTALL_HINT = "pip install 'visurf[step]' (or: pip install cadquery-ocp-novtk)"
#: Tolerance given to OpenCASCADE for the face / edge built on the exact geometry (metres).
TOPOLOGY_TOL_M = 1e-9
#: OpenCASCADE static parameters set for the write: file unit and session unit.
STEP_UNITS = {"write.step.unit": "M", "xstep.cascade.unit": "M"}


def occ() -> SimpleNamespace:
    """The OpenCASCADE names the writer uses, imported on first use.

    Raises:
        ExportError: if the optional package is not installed (says how to install it).
    """
    try:
        with interrupts_held():  # Ctrl-C while OpenCASCADE loads: not a missing package
            from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace
            from OCP.Geom import Geom_BSplineCurve, Geom_BSplineSurface
            from OCP.gp import gp_Pnt
            from OCP.IFSelect import IFSelect_ReturnStatus
            from OCP.Interface import Interface_Static
            from OCP.Message import Message, Message_Gravity
            from OCP.OCP.collections import (
                Array1_double,
                Array1_gp_Pnt,
                Array1_int,
                Array2_double,
                Array2_gp_Pnt,
            )
            from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
    except ImportError as err:
        raise ExportError(
            f"STEP export needs OpenCASCADE's Python wheel, which is not installed: {INSTALL_HINT}"
        ) from err
    return SimpleNamespace(
        BRepBuilderAPI_MakeEdge=BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace=BRepBuilderAPI_MakeFace,
        Geom_BSplineCurve=Geom_BSplineCurve,
        Geom_BSplineSurface=Geom_BSplineSurface,
        gp_Pnt=gp_Pnt,
        IFSelect_ReturnStatus=IFSelect_ReturnStatus,
        Interface_Static=Interface_Static,
        Message=Message,
        Message_Gravity=Message_Gravity,
        Array1_double=Array1_double,
        Array1_gp_Pnt=Array1_gp_Pnt,
        Array1_int=Array1_int,
        Array2_double=Array2_double,
        Array2_gp_Pnt=Array2_gp_Pnt,
        STEPControl_AsIs=STEPControl_AsIs,
        STEPControl_Writer=STEPControl_Writer,
    )


def _knots_and_mults(o: SimpleNamespace, knots: FloatArray) -> tuple[Any, Any]:
    values, mults = np.unique(knots, return_counts=True)
    arr_k, arr_m = o.Array1_double(1, values.size), o.Array1_int(1, values.size)
    for i, (k, m) in enumerate(zip(values, mults, strict=True)):
        arr_k.SetValue(i + 1, float(k))
        arr_m.SetValue(i + 1, int(m))
    return arr_k, arr_m


def _gp(o: SimpleNamespace, xyz: FloatArray) -> Any:
    return o.gp_Pnt(float(xyz[0]), float(xyz[1]), float(xyz[2]))


def _surface_shape(o: SimpleNamespace, surface: BSplineSurface) -> Any:
    (p, q), (ku, kv) = surface.degree, surface.knots
    a_u, b_u = active_range(p, ku, surface.shape[0])
    a_v, b_v = active_range(q, kv, surface.shape[1])
    pts = points_3d(surface.control_points, what="STEP")[a_u:b_u, a_v:b_v]
    n_u, n_v = b_u - a_u, b_v - a_v
    poles = o.Array2_gp_Pnt(1, n_u, 1, n_v)
    for i in range(n_u):
        for j in range(n_v):
            poles.SetValue(i + 1, j + 1, _gp(o, pts[i, j]))
    uk, um = _knots_and_mults(o, ku[a_u : b_u + p + 1])
    vk, vm = _knots_and_mults(o, kv[a_v : b_v + q + 1])
    if surface.weights is None:
        geom = o.Geom_BSplineSurface(poles, uk, vk, um, vm, p, q, False, False)
    else:
        w = surface.weights[a_u:b_u, a_v:b_v]
        weights = o.Array2_double(1, n_u, 1, n_v)
        for i in range(n_u):
            for j in range(n_v):
                weights.SetValue(i + 1, j + 1, float(w[i, j]))
        geom = o.Geom_BSplineSurface(poles, weights, uk, vk, um, vm, p, q, False, False)
    return o.BRepBuilderAPI_MakeFace(geom, TOPOLOGY_TOL_M).Face()


def _curve_shape(o: SimpleNamespace, curve: BSplineCurve) -> Any:
    p, knots = curve.degree, curve.knots
    a, b = active_range(p, knots, curve.n_control)
    pts = points_3d(curve.control_points, what="STEP")[a:b]
    poles = o.Array1_gp_Pnt(1, b - a)
    for i in range(b - a):
        poles.SetValue(i + 1, _gp(o, pts[i]))
    ks, ms = _knots_and_mults(o, knots[a : b + p + 1])
    if curve.weights is None:
        geom = o.Geom_BSplineCurve(poles, ks, ms, p, False)
    else:
        weights = o.Array1_double(1, b - a)
        for i in range(b - a):
            weights.SetValue(i + 1, float(curve.weights[a + i]))
        geom = o.Geom_BSplineCurve(poles, weights, ks, ms, p, False)
    return o.BRepBuilderAPI_MakeEdge(geom).Edge()


@contextmanager
def _quiet_metres(o: SimpleNamespace) -> Iterator[None]:
    """Metres in file and session, OpenCASCADE's console chatter off; restored after."""
    saved = {name: o.Interface_Static.CVal_s(name) for name in STEP_UNITS}
    printers = o.Message.DefaultMessenger_s().Printers()
    levels = []
    for i in range(1, printers.Length() + 1):
        printer = printers.Value(i)
        levels.append((printer, printer.GetTraceLevel()))
        printer.SetTraceLevel(o.Message_Gravity.Message_Fail)
    try:
        for name, value in STEP_UNITS.items():
            o.Interface_Static.SetCVal_s(name, value)
        yield
    finally:
        for name, value in saved.items():
            o.Interface_Static.SetCVal_s(name, value)
        for printer, level in levels:
            printer.SetTraceLevel(level)


def write_step(form: BSplineCurve | BSplineSurface, path: str | os.PathLike[str]) -> Path:
    """Write ``form`` as a STEP (AP214) file: a face on the exact B-spline surface, or an edge.

    Raises:
        ExportError: if OpenCASCADE is not installed (with the install command),
            rejects the geometry, or the path cannot be written.
    """
    o = occ()
    form = check_form(form, what="STEP")
    writer = o.STEPControl_Writer()  # initialises the STEP statics the units live in
    with _quiet_metres(o):
        try:
            if isinstance(form, BSplineSurface):
                shape = _surface_shape(o, form)
            else:
                shape = _curve_shape(o, form)
        except Exception as err:  # OpenCASCADE raises its own Standard_Failure types
            raise ExportError(f"OpenCASCADE rejected the form for STEP: {err}") from err
        status = writer.Transfer(shape, o.STEPControl_AsIs)
        if status != o.IFSelect_ReturnStatus.IFSelect_RetDone:
            raise ExportError(f"OpenCASCADE could not translate the form to STEP ({status})")

        def write(tmp: Path) -> None:
            result = writer.Write(str(tmp))
            if result != o.IFSelect_ReturnStatus.IFSelect_RetDone:
                raise OSError(f"OpenCASCADE could not write {tmp} ({result})")

        return write_atomically(path, write, what="STEP", error=ExportError)
