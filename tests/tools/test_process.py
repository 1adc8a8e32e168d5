"""Deformation processes: file round trip, bit-identical replay, editing, rejection."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from visurf.errors import DeformationError, FormatError
from visurf.forms import BSplineSurface, flat_patch
from visurf.tools import (
    DeformationProcess,
    Locus,
    ProcessStep,
    PushTool,
    default_registry,
    load_process,
    process_to_dict,
    replay_process,
    save_process,
)


def _stroke(x0: float, x1: float, depth: float, n: int = 5, t0: float = 0.0) -> tuple[Locus, ...]:
    return tuple(
        Locus(
            (x0 + (x1 - x0) * k / (n - 1), 0.013, 0.04 - depth),
            (0.0, 0.0, math.sin(0.1 * k), math.cos(0.1 * k)),
            t0 + 0.002 * k,
        )
        for k in range(n)
    )


@pytest.fixture
def process(wavy_surface: BSplineSurface) -> DeformationProcess:
    push = {"kind": "push", "size_m": 0.15, "tip_radius_m": 0.05}
    swell = {"kind": "swell", "size_m": 0.12, "tip_radius_m": 0.05}
    return DeformationProcess(
        wavy_surface,
        (
            ProcessStep(push, _stroke(-0.1, 0.1, 0.02)),
            ProcessStep(swell, _stroke(0.2, 0.25, 0.015, n=3, t0=1.0)),
        ),
    )


def _same(a, b) -> bool:
    return (
        a.degree == b.degree
        and all(np.array_equal(x, y) for x, y in zip(a.knots, b.knots, strict=True))
        and np.array_equal(a.control_points, b.control_points)
    )


def test_round_trip_and_bit_identical_replay(process, tmp_path):
    reg = default_registry(entry_points=False)
    path = tmp_path / "p.json"
    save_process(path, process)
    loaded = load_process(path)
    assert loaded == process
    final = replay_process(process, reg)
    again = replay_process(loaded, default_registry(entry_points=False))
    assert _same(final, again)  # bit for bit
    assert not _same(final, process.initial_form)  # the steps did deform
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]  # no temp file left
    assert json.loads(path.read_text())["format"] == "visurf.process"


def test_compaction_tolerance_round_trips_as_version_2_and_replays_compacted(process, tmp_path):
    reg = default_registry(entry_points=False)
    assert process_to_dict(process)["version"] == 1  # no compaction: the file as before
    # a fine net: a push moves the few control points around its contact, so the
    # knots inserted at its region's far bounds are not needed
    fine = DeformationProcess(flat_patch(40, 40), process.steps)
    compacted = DeformationProcess(fine.initial_form, fine.steps, compaction_tol_m=1e-9)
    data = process_to_dict(compacted)
    assert data["version"] == 2 and data["compaction_tol_m"] == 1e-9
    save_process(tmp_path / "c.json", compacted)
    loaded = load_process(tmp_path / "c.json")
    assert loaded == compacted and loaded.with_step(process.steps[0]).compaction_tol_m == 1e-9
    final = replay_process(loaded, reg)
    plain = replay_process(fine, reg)
    assert _same(final, replay_process(compacted, reg))  # deterministic
    # compaction removed knots the pushes inserted (each time moving the form by
    # 1e-9 m at most; later pushes then see other knots, so the two sessions differ)
    assert sum(k.size for k in final.knots) < sum(k.size for k in plain.knots)


def test_edited_process_replays_to_the_edited_result(process):
    reg = default_registry(entry_points=False)
    original = replay_process(process, reg)
    bigger = process.edit_step(0, tool={**process.steps[0].tool, "size_m": 0.3})
    moved = process.edit_step(1, loci=_stroke(-0.25, -0.2, 0.015, n=3, t0=1.0))
    other_tool = process.edit_step(1, tool={"kind": "push", "size_m": 0.12, "tip_radius_m": 0.05})
    for edited in (bigger, moved, other_tool):
        result = replay_process(edited, reg)
        assert not _same(result, original)
        # the edited result is what applying the edited steps by hand gives
        form = edited.initial_form
        for step in edited.steps:
            tool = reg.make(step.tool)
            for locus in step.loci:
                form = tool.deform(form, locus).form
        assert _same(result, form)
    # a bigger tool deforms a wider area: 0.2 m beside the first stroke only
    # the 0.3 m tool reaches (the swell of step 1 is elsewhere)
    uv = (0.5, 0.713)
    base = process.initial_form.evaluate(*uv)
    assert np.linalg.norm(original.evaluate(*uv) - base) <= 1e-12
    assert np.linalg.norm(replay_process(bigger, reg).evaluate(*uv) - base) > 1e-4


def test_failing_step_names_its_index_and_returns_nothing(process):
    reg = default_registry(entry_points=False)
    bad = process.with_step(ProcessStep({"kind": "push", "size_m": -2.0}, _stroke(0, 0.1, 0.02)))
    with pytest.raises(DeformationError, match=r"step 2 .*size_m"):
        replay_process(bad, reg)
    unknown = process.edit_step(0, tool={"kind": "os.system"})
    with pytest.raises(DeformationError, match=r"step 0 .*unknown tool kind"):
        replay_process(unknown, reg)

    class Exploding(PushTool):
        kind = "exploding"

        def deform(self, form, locus):
            if locus.time_s > 0.003:
                raise RuntimeError("boom")
            return super().deform(form, locus)

    reg.register("exploding", Exploding)
    boom = process.edit_step(0, tool={"kind": "exploding", "size_m": 0.15, "tip_radius_m": 0.05})
    before = process.initial_form.control_points.copy()
    with pytest.raises(DeformationError, match=r"step 0 \(tool 'exploding'\), locus 2"):
        replay_process(boom, reg)
    np.testing.assert_array_equal(process.initial_form.control_points, before)


def _write(tmp_path, data) -> str:
    path = tmp_path / "bad.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


@pytest.mark.parametrize(
    ("mutate", "words"),
    [
        (lambda d: d.update(version=3), "'version' is 3, newer"),
        (lambda d: d.update(version=2), "no field 'compaction_tol_m'"),
        (lambda d: d.update(version=2, compaction_tol_m=-1e-9), "'compaction_tol_m' must be >= 0"),
        (lambda d: d.update(compaction_tol_m=1e-9), "unknown field 'compaction_tol_m'"),
        (lambda d: d.update(format="visurf.form"), "'format'"),
        (lambda d: d.pop("steps"), "no field 'steps'"),
        (lambda d: d.update(extra=1), "unknown field 'extra'"),
        (
            lambda d: d["steps"][1]["loci"][0].update(position_m=[0, 1]),
            r"steps\[1\]\.loci\[0\]\.position_m",
        ),
        (
            lambda d: d["steps"][0]["loci"][2].update(time_s="soon"),
            r"steps\[0\]\.loci\[2\]\.time_s",
        ),
        (
            lambda d: d["steps"][0]["loci"][3].update(time_s=-1.0),
            r"steps\[0\]\.loci\[3\]\.time_s.*time order",
        ),
        (
            lambda d: d["steps"][0]["loci"][0].update(orientation_xyzw=[0, 0, 0, 0]),
            "zero quaternion",
        ),
        (lambda d: d["steps"][0].update(tool={"size_m": 1}), r"steps\[0\]\.tool"),
        (lambda d: d["steps"][0].pop("loci"), r"steps\[0\] has no field 'loci'"),
        (lambda d: d["initial_form"].update(degree=[3]), "initial_form"),
    ],
)
def test_malformed_files_are_rejected_naming_the_field(process, tmp_path, mutate, words):
    data = process_to_dict(process)
    mutate(data)
    with pytest.raises(FormatError, match=words):
        load_process(_write(tmp_path, data))


def test_non_json_and_nan_are_rejected(process, tmp_path):
    with pytest.raises(FormatError, match="not valid JSON"):
        load_process(_write(tmp_path, "{'python': True}"))
    text = json.dumps(process_to_dict(process)).replace("0.013", "NaN", 1)
    with pytest.raises(FormatError, match="NaN"):
        load_process(_write(tmp_path, text))


def test_save_is_atomic_and_refuses_unserialisable_specs(process, tmp_path):
    path = tmp_path / "keep.json"
    save_process(path, process)
    before = path.read_bytes()
    bad = process.edit_step(0, tool={"kind": "push", "size_m": object()})
    with pytest.raises(FormatError, match=r"steps\[0\]\.tool"):
        save_process(path, bad)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.json"]
