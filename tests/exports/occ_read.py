"""Reading exports back with OpenCASCADE (the optional extra ``step``), for the tests.

OpenCASCADE's STEP and IGES readers share no code with ViSurf's writers.
Each helper skips the calling test when OpenCASCADE is not installed.
"""

from __future__ import annotations

from pathlib import Path

import pytest

SKIP_REASON = "OpenCASCADE is the optional extra 'step': pip install 'visurf[step]'"


def read_shape(path: Path):  # type: ignore[no-untyped-def]
    pytest.importorskip("OCP", reason=SKIP_REASON)
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.IGESControl import IGESControl_Reader
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Reader

    iges = path.suffix.lower() in (".igs", ".iges")
    reader = IGESControl_Reader() if iges else STEPControl_Reader()
    saved = Interface_Static.CVal_s("xstep.cascade.unit")
    Interface_Static.SetCVal_s("xstep.cascade.unit", "M")  # read in metres, unscaled
    try:
        assert reader.ReadFile(str(path)) == IFSelect_ReturnStatus.IFSelect_RetDone
        assert reader.TransferRoots() == 1
        return reader.OneShape()
    finally:
        Interface_Static.SetCVal_s("xstep.cascade.unit", saved)


def only(shape, kind):  # type: ignore[no-untyped-def]
    from OCP.TopExp import TopExp_Explorer

    found = []
    explorer = TopExp_Explorer(shape, kind)
    while explorer.More():
        found.append(explorer.Current())
        explorer.Next()
    assert len(found) == 1
    return found[0]


def read_surface(path: Path):  # type: ignore[no-untyped-def]
    shape = read_shape(path)
    from OCP.BRep import BRep_Tool
    from OCP.Geom import Geom_BSplineSurface
    from OCP.TopAbs import TopAbs_ShapeEnum
    from OCP.TopoDS import TopoDS

    face = TopoDS.Face(only(shape, TopAbs_ShapeEnum.TopAbs_FACE))
    geom = BRep_Tool.Surface_s(face)
    assert isinstance(geom, Geom_BSplineSurface)
    return geom


def read_curve(path: Path):  # type: ignore[no-untyped-def]
    shape = read_shape(path)
    from OCP.BRep import BRep_Tool
    from OCP.Geom import Geom_BSplineCurve
    from OCP.TopAbs import TopAbs_ShapeEnum
    from OCP.TopoDS import TopoDS

    edge = TopoDS.Edge(only(shape, TopAbs_ShapeEnum.TopAbs_EDGE))
    geom = BRep_Tool.Curve_s(edge, 0.0, 0.0)
    assert isinstance(geom, Geom_BSplineCurve)
    return geom


def xyz(p) -> list[float]:  # type: ignore[no-untyped-def]
    return [p.X(), p.Y(), p.Z()]
