"""Choosing the format, refusing bad requests, and never leaving a torn file."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pyiges
import pytest
import rhino3dm
from export_cases import SURFACES

from visurf._atomic import write_atomically
from visurf.errors import ExportError, OutputError, VisurfError
from visurf.exports import EXPORT_FORMATS, export_form, find_format
from visurf.forms import BSplineCurve, BSplineSurface

SURFACE = SURFACES["wavy-clamped"]


@pytest.mark.parametrize(
    ("name", "fmt"),
    [
        ("a.3dm", "3dm"),
        ("a.IGS", "iges"),
        ("a.iges", "iges"),
        ("a.obj", "obj"),
        ("a.Stl", "stl"),
        ("a.ply", "ply"),
        ("a.step", "step"),
        ("a.stp", "step"),
    ],
)
def test_extension_chooses_the_format(name: str, fmt: str):
    assert find_format(name).name == fmt


def test_explicit_format_wins_over_the_extension(tmp_path: Path):
    path = export_form(SURFACE, tmp_path / "model.dat", format="IGES")
    (srf,) = pyiges.read(str(path)).bspline_surfaces()
    np.testing.assert_array_equal(srf.knot1, SURFACE.knots[0])
    path = export_form(SURFACE, tmp_path / "model.igs", format=".3dm")
    assert isinstance(rhino3dm.File3dm.Read(str(path)).Objects[0].Geometry, rhino3dm.NurbsSurface)


def test_unknown_format_names_it_and_lists_the_known_ones(tmp_path: Path):
    with pytest.raises(ExportError, match=r"unknown export format 'dxf'.*3dm, iges") as info:
        export_form(SURFACE, tmp_path / "a.igs", format="dxf")
    assert isinstance(info.value, VisurfError) and isinstance(info.value, ValueError)
    with pytest.raises(ExportError, match=r"'\.dxf'.*\.igs"):
        export_form(SURFACE, tmp_path / "a.dxf")
    with pytest.raises(ExportError, match="no extension"):
        export_form(SURFACE, tmp_path / "model")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fmt", [f.name for f in EXPORT_FORMATS if f.name != "step"])
def test_missing_folder_is_a_clear_error_naming_the_path(tmp_path: Path, fmt: str):
    target = tmp_path / "no" / "such" / "folder" / f"out.{fmt}"
    with pytest.raises(ExportError, match=str(target.parent)) as info:
        export_form(SURFACE, target)
    assert str(target) in str(info.value)
    assert isinstance(info.value.__cause__, OSError)


def test_parent_that_is_a_file_and_target_that_is_a_folder(tmp_path: Path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    with pytest.raises(ExportError, match=r"file\.txt"):
        export_form(SURFACE, blocker / "out.igs")
    folder = tmp_path / "looks-like.igs"
    folder.mkdir()
    with pytest.raises(ExportError, match="is a folder"):
        export_form(SURFACE, folder)


def test_failed_write_leaves_the_old_file_whole_and_no_temp_file(tmp_path: Path):
    target = tmp_path / "model.igs"
    target.write_text("the previous export")

    def torn(tmp: Path) -> None:
        tmp.write_text("half of a new")
        raise OSError(28, "No space left on device")

    # a full disk is no mistake in the path: OutputError (exit 1), not the writer's ExportError
    with pytest.raises(OutputError, match="No space left"):
        write_atomically(target, torn, what="IGES", error=ExportError)
    assert target.read_text() == "the previous export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.igs"]

    def interrupted(tmp: Path) -> None:
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomically(target, interrupted, what="IGES", error=ExportError)
    assert target.read_text() == "the previous export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.igs"]


@pytest.mark.parametrize("fmt", [f.name for f in EXPORT_FORMATS if f.name != "step"])
def test_export_replaces_a_file_whole_and_leaves_nothing_else(tmp_path: Path, fmt: str):
    target = tmp_path / f"model.{fmt}"
    target.write_bytes(b"old" * 100_000)
    export_form(SURFACE, target, resolution=4)
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]
    assert b"oldold" not in target.read_bytes()
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644


def test_a_curve_refused_by_a_mesh_format_keeps_the_old_file(tmp_path: Path):
    target = tmp_path / "c.obj"
    target.write_text("old mesh")
    curve = BSplineCurve(1, [0, 0, 1, 1], [[0, 0, 0], [1, 0, 0]])
    with pytest.raises(ExportError, match="curve"):
        export_form(curve, target)
    assert target.read_text() == "old mesh"


def test_not_a_form_is_a_type_error(tmp_path: Path):
    with pytest.raises(TypeError, match="BSplineCurve or BSplineSurface"):
        export_form(np.zeros((3, 3)), tmp_path / "a.igs")


@pytest.mark.parametrize("fmt", ["3dm", "iges"])
def test_more_than_three_coordinates_is_refused(tmp_path: Path, fmt: str):
    knots = [0, 0, 1, 1]
    surface = BSplineSurface((1, 1), (knots, knots), np.zeros((2, 2, 4)))
    with pytest.raises(ExportError, match="4 coordinates"):
        export_form(surface, tmp_path / "a", format=fmt)
    assert list(tmp_path.iterdir()) == []
