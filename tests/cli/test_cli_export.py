"""``visurf export``: the sculpted plate to every format, each read back and compared.

The sculpted plate is a real case: a 16 x 16 patch refined by many strokes
into a dense, non-uniform knot net. NURBS formats must give back its exact
net; meshes must lie on it (read with rhino3dm, pyiges, OpenCASCADE and
trimesh, none of which shares code with the writers).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rhino3dm
import trimesh
from cli_helpers import Sculpted, assert_one_line_error, run_cli

from visurf.cli import EXIT_FAILED, EXIT_USAGE
from visurf.exports import EXPORT_FORMATS

TOL = 1e-9
RES = 7


def _grid_params(surface, n: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    (u0, u1), (v0, v1) = surface.domain
    u, v = np.meshgrid(np.linspace(u0, u1, n), np.linspace(v0, v1, n), indexing="ij")
    return u.reshape(-1), v.reshape(-1)


@pytest.fixture(scope="module")
def exported(sculpted: Sculpted, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every format at once (``--format all``), as the command names the files."""
    folder = tmp_path_factory.mktemp("exported")
    from visurf.cli import main

    formats = ["all"]
    try:
        import OCP  # noqa: F401
    except ImportError:  # STEP is an optional extra: ask for the others only
        formats = [f.name for f in EXPORT_FORMATS if f.name != "step"]
    argv = ["export", str(sculpted.final_path), "--out-dir", str(folder), "--resolution", str(RES)]
    for f in formats:
        argv += ["--format", f]
    assert main(argv) == 0
    return {p.suffix: p for p in folder.iterdir()}


def test_every_format_is_written_named_after_the_form(exported: dict[str, Path]) -> None:
    want = {".3dm", ".igs", ".obj", ".stl", ".ply"}
    assert want <= set(exported)
    assert all(p.stem == "plate" and p.stat().st_size > 0 for p in exported.values())


def test_3dm_reads_back_with_the_exact_net(exported: dict[str, Path], sculpted: Sculpted) -> None:
    form = sculpted.final
    model = rhino3dm.File3dm.Read(str(exported[".3dm"]))
    (obj,) = model.Objects
    srf = obj.Geometry
    assert isinstance(srf, rhino3dm.NurbsSurface)
    n_u, n_v = form.shape
    assert (srf.Points.CountU, srf.Points.CountV) == (n_u, n_v)
    net = np.array(
        [
            [[srf.Points[i, j].X, srf.Points[i, j].Y, srf.Points[i, j].Z] for j in range(n_v)]
            for i in range(n_u)
        ]
    )
    np.testing.assert_allclose(net, form.control_points, rtol=0, atol=TOL)
    ku, kv = form.knots
    assert np.array_equal(list(srf.KnotsU), ku[1:-1]) and np.array_equal(list(srf.KnotsV), kv[1:-1])
    u, v = _grid_params(form, 5)
    got = np.array(
        [[p.X, p.Y, p.Z] for p in (srf.PointAt(a, b) for a, b in zip(u, v, strict=True))]
    )
    np.testing.assert_allclose(got, form.evaluate(u, v), rtol=0, atol=TOL)


def test_iges_reads_back_with_the_exact_net(exported: dict[str, Path], sculpted: Sculpted) -> None:
    pyiges = pytest.importorskip("pyiges")
    form = sculpted.final
    (srf,) = pyiges.read(str(exported[".igs"])).bspline_surfaces()
    n_u, n_v = form.shape
    assert (srf.k1 + 1, srf.k2 + 1) == (n_u, n_v)
    assert (srf.m1, srf.m2) == form.degree
    # the first index (u) runs fastest in the file
    net = np.asarray(srf.control_points()).reshape(n_v, n_u, 3).transpose(1, 0, 2)
    np.testing.assert_allclose(net, form.control_points, rtol=0, atol=TOL)
    np.testing.assert_array_equal(srf.knot1, form.knots[0])
    np.testing.assert_array_equal(srf.knot2, form.knots[1])


def test_step_reads_back_in_opencascade(exported: dict[str, Path], sculpted: Sculpted) -> None:
    if ".step" not in exported:
        pytest.skip("STEP is the optional extra 'step' (OpenCASCADE), not installed")
    from OCP.BRep import BRep_Tool
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_ShapeEnum
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(exported[".step"])) == IFSelect_ReturnStatus.IFSelect_RetDone
    reader.TransferRoots()
    explorer = TopExp_Explorer(reader.OneShape(), TopAbs_ShapeEnum.TopAbs_FACE)
    geom = BRep_Tool.Surface_s(TopoDS.Face(explorer.Current()))
    n_u, n_v = sculpted.final.shape
    assert (geom.NbUPoles(), geom.NbVPoles()) == (n_u, n_v)
    # OpenCASCADE reads in millimetres by default; compare the shape, scale-free
    poles = np.array(
        [
            [[(p := geom.Pole(i + 1, j + 1)).X(), p.Y(), p.Z()] for j in range(n_v)]
            for i in range(n_u)
        ]
    )
    want = sculpted.final.control_points
    scale = np.ptp(poles[..., 0]) / np.ptp(want[..., 0])
    np.testing.assert_allclose(poles / scale, want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_mesh_vertices_lie_on_the_form(
    exported: dict[str, Path], sculpted: Sculpted, suffix: str
) -> None:
    mesh = trimesh.load(exported[suffix], process=False)
    assert len(mesh.vertices) == RES * RES and len(mesh.faces) == 2 * (RES - 1) ** 2
    u, v = _grid_params(sculpted.final, RES)
    np.testing.assert_allclose(mesh.vertices, sculpted.final.evaluate(u, v), rtol=0, atol=TOL)


def test_stl_triangles_lie_on_the_form(exported: dict[str, Path], sculpted: Sculpted) -> None:
    mesh = trimesh.load(exported[".stl"], process=False)
    assert len(mesh.faces) == 2 * (RES - 1) ** 2
    u, v = _grid_params(sculpted.final, RES)
    on_form = sculpted.final.evaluate(u, v)
    corners = mesh.triangles.reshape(-1, 3)
    # every corner is one of the sampled surface points
    dist = np.linalg.norm(corners[:, None, :] - on_form[None, :, :], axis=2).min(axis=1)
    assert dist.max() < TOL


def test_one_file_by_extension_from_a_recording(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, tmp_path: Path
) -> None:
    out = tmp_path / "end.3dm"
    code, stdout, _ = run_cli(
        capsys, "export", str(sculpted.recording), "-o", str(out), "--form", "plate"
    )
    assert code == 0 and str(out) in stdout
    srf = rhino3dm.File3dm.Read(str(out)).Objects[0].Geometry
    # the recording's last state is the final form
    assert (srf.Points.CountU, srf.Points.CountV) == sculpted.final.shape


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--format", "dwg"], ["'dwg'", "3dm"]),
        ([], ["--format"]),
        (["-o", "a.xyz"], ["a.xyz"]),
        (["--format", "obj", "--format", "stl", "-o", "a.obj"], ["one file"]),
        (["--format", "obj", "--out-dir", "no/such/dir"], ["no/such/dir"]),
        (["--format", "obj", "--resolution", "1"], ["resolution"]),
    ],
)
def test_user_mistakes_are_one_line_exit_2(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, args: list[str], words: list[str]
) -> None:
    code, _, err = run_cli(capsys, "export", str(sculpted.final_path), *args)
    assert code == EXIT_USAGE
    assert_one_line_error(err, *words)


def test_a_recording_without_the_form_names_the_ones_it_has(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, tmp_path: Path
) -> None:
    code, _, err = run_cli(
        capsys, "export", str(sculpted.recording), "-o", str(tmp_path / "a.obj"), "--form", "lid"
    )
    assert code == EXIT_USAGE
    assert_one_line_error(err, "'lid'", "plate")
    assert not (tmp_path / "a.obj").exists()


def test_a_full_disk_fails_all_formats_and_leaves_nothing(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, small_disk: Path
) -> None:
    """--format all is all or nothing: the disk fills on one file, none is left, exit 1."""
    argv = ["export", str(sculpted.final_path), "--out-dir", str(small_disk)]
    for f in (f.name for f in EXPORT_FORMATS if f.name != "step"):
        argv += ["--format", f]
    code, _, err = run_cli(capsys, *argv, "--resolution", "200")  # meshes of megabytes
    assert code == EXIT_FAILED, err
    line = err.strip().splitlines()[-1]
    assert "No space left on device" in line and str(small_disk) in line, line
    assert "Traceback" not in err
    assert list(small_disk.iterdir()) == []  # not one file, not one staging folder


@pytest.mark.parametrize("target", ["-o", "--out-dir"])
def test_a_read_only_folder_is_refused_before_the_export(
    capsys: pytest.CaptureFixture[str], sculpted: Sculpted, read_only_folder: Path, target: str
) -> None:
    where = read_only_folder / "plate.obj" if target == "-o" else read_only_folder
    code, _, err = run_cli(
        capsys, "export", str(sculpted.final_path), target, str(where), "-f", "obj"
    )
    assert code == EXIT_USAGE
    assert_one_line_error(err, str(read_only_folder))
    assert "read-only" in err.lower()
