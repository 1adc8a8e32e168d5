"""Tool registry: built-ins, user tools by code, config and entry point, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from visurf.errors import ConfigError, DeformationError, ToolSpecError
from visurf.tools import Locus, PushTool, SwellTool, Tool, ToolRegistry, default_registry

EXAMPLE_SRC = Path(__file__).resolve().parents[2] / "examples" / "dimple_tool" / "src"


def test_default_registry_has_the_built_ins_and_is_new_each_time():
    reg = default_registry(entry_points=False)
    assert {"push", "swell", "trowel", "curving", "twist"} <= set(reg.kinds())
    reg.register("mine", PushTool)
    assert "mine" not in default_registry(entry_points=False)  # no shared state


def test_make_push_and_spec_round_trip():
    reg = default_registry(entry_points=False)
    tool = reg.make({"kind": "push", "size_m": 0.08, "tip_radius_m": 0.01, "continuity": 1})
    assert isinstance(tool, PushTool) and isinstance(tool, Tool)
    assert reg.make(tool.spec()) == tool
    assert reg.make(tool.spec()) is reg.make(tool.spec())  # built once per spec
    swell = reg.make({"kind": "swell"})
    assert isinstance(swell, SwellTool) and swell.spec().kind == "swell"


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"kind": "trowl"}, "unknown tool kind 'trowl'"),
        ({"size_m": 1.0}, "no field 'kind'"),
        ({"kind": "push", "radius": 1.0}, r"tool 'push': \$\.radius: unknown parameter"),
        (
            {"kind": "push", "size_m": "big"},
            r"\$\.size_m: expected a number > 0 and <= 10, got \"big\"",
        ),
        # ranges too: a NaN, a negative size, a tool 1e300 m long
        ({"kind": "push", "size_m": float("nan")}, r"\$\.size_m: expected a number > 0"),
        ({"kind": "trowel", "length_m": -0.1}, r"\$\.length_m: expected a number > 0"),
        ({"kind": "trowel", "length_m": 1e300}, r"\$\.length_m: .*<= 10, got 1e\+300"),
        ({"kind": "curving", "blend": 2.0}, r"\$\.blend: expected a number in \[0, 1\], got 2\.0"),
        ({"kind": "push", "size_m": -1.0}, "size_m"),
        ({"kind": "push", "min_movable": 0}, "min_movable"),
        ({"kind": "Push"}, "lower-case"),
        ("push", "mapping"),
    ],
)
def test_bad_specs_name_the_key(spec, words):
    reg = default_registry(entry_points=False)
    with pytest.raises(ToolSpecError, match=words) as info:
        reg.make(spec)
    assert isinstance(info.value, DeformationError) and isinstance(info.value, ConfigError)


def test_missing_required_parameter_is_named():
    class Needs:
        kind = "needs"

        def __init__(self, width_m: float) -> None:
            self.width_m = width_m

    reg = ToolRegistry()
    reg.register("needs", Needs)
    with pytest.raises(ToolSpecError, match=r"tool 'needs': \$\.width_m: is required"):
        reg.make({"kind": "needs"})


def test_factory_must_return_a_tool():
    reg = ToolRegistry()
    reg.register("bad", dict)
    with pytest.raises(ToolSpecError, match="lacks the Tool protocol"):
        reg.make({"kind": "bad"})


def test_register_rules():
    reg = ToolRegistry()
    reg.register("push", PushTool)
    with pytest.raises(ToolSpecError, match="already registered"):
        reg.register("push", PushTool)
    reg.register("push", SwellTool, replace=True)
    assert isinstance(reg.make({"kind": "push"}), SwellTool)
    with pytest.raises(ToolSpecError, match="import path"):
        reg.register("x", "not a path")
    reg.register("ghost", "no_such_module_here:Tool")
    with pytest.raises(ToolSpecError, match="cannot import"):
        reg.make({"kind": "ghost"})


def _dimple_deforms(reg: ToolRegistry, flat_surface) -> None:
    tool = reg.make({"kind": "dimple", "depth_m": 0.004, "size_m": 0.1})
    assert reg.make(tool.spec()).spec() == tool.spec()
    result = tool.deform(flat_surface, Locus((0.0, 0.0, 0.002)))
    assert result.changed
    # the contact point sank by depth_m, away from the probe
    np.testing.assert_allclose(result.form.evaluate(0.5, 0.5), [0.0, 0.0, -0.004], atol=1e-9)


def test_user_tool_from_a_config_mapping(monkeypatch, flat_surface):
    monkeypatch.syspath_prepend(str(EXAMPLE_SRC))
    reg = default_registry(entry_points=False)
    reg.register_paths({"dimple": "dimple_tool:DimpleTool"})
    _dimple_deforms(reg, flat_surface)
    with pytest.raises(ToolSpecError, match=r"tools\['oops'\]"):
        reg.register_paths({"fine": "dimple_tool:DimpleTool", "oops": 3})
    assert "fine" not in reg  # all or nothing


def test_user_tool_from_an_entry_point(tmp_path, monkeypatch, flat_surface):
    """An installed package's ``visurf.tools`` entry point (a dist-info on sys.path)."""
    dist = tmp_path / "visurf_dimple_tool-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: visurf-dimple-tool\nVersion: 0.1.0\n"
    )
    (dist / "entry_points.txt").write_text(
        "[visurf.tools]\ndimple = dimple_tool:DimpleTool\npush = dimple_tool:DimpleTool\n"
    )
    monkeypatch.syspath_prepend(str(EXAMPLE_SRC))
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = default_registry()
    assert "dimple" in reg.kinds()
    assert isinstance(reg.make({"kind": "push"}), PushTool)  # a built-in is not shadowed
    _dimple_deforms(reg, flat_surface)


def test_every_built_in_is_a_tool_whose_spec_rebuilds_it():
    import visurf.tools as tools

    reg = default_registry(entry_points=False)
    exported = {"push": tools.PushTool, "swell": tools.SwellTool, "trowel": tools.TrowelTool}
    exported |= {"curving": tools.CurvingTool, "twist": tools.TwistTool}
    for kind in ("push", "swell", "trowel", "curving", "twist"):
        tool = reg.make({"kind": kind})
        assert isinstance(tool, Tool) and type(tool) is exported[kind]
        assert tool.spec().kind == kind
        assert reg.make(tool.spec()).spec() == tool.spec()


def test_numpy_numbers_in_spec_data_are_numbers():
    reg = default_registry(entry_points=False)
    spec = reg.spec({"kind": "push", "size_m": np.float64(0.04), "min_movable": np.int64(3)})
    assert spec == reg.spec({"kind": "push", "size_m": 0.04, "min_movable": 3})
    assert type(spec.size_m) is float and type(spec.min_movable) is int
