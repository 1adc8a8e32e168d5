"""Experiment specs: axes over parameter paths, grid and seeded draws, one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from experiments_helpers import GRID, make_process, write_spec

from visurf.errors import ConfigError
from visurf.experiments import Experiment, expand, format_path, load_spec, parse_path
from visurf.experiments._launch_base import LaunchBase
from visurf.experiments._paths import All, Index, Key, Match, set_in
from visurf.experiments._process_base import edited_process
from visurf.launch import parse_launch
from visurf.tools import default_registry, replay_process


def test_paths_parse_select_and_set() -> None:
    tokens = parse_path("steps[kind=curving].tool.radius_m")
    assert tokens == (Key("steps"), Match("kind", "curving"), Key("tool"), Key("radius_m"))
    assert parse_path("steps[*].loci[-1]") == (Key("steps"), All(), Key("loci"), Index(-1))
    assert (
        format_path(parse_path('params."/hand/stiffness_n_per_m"'))
        == 'params."/hand/stiffness_n_per_m"'
    )
    data = {"forms": [{"id": "plate", "hardness_n": 2.0}, {"id": "lid", "hardness_n": 3.0}]}
    assert set_in(data, parse_path("forms.lid.hardness_n"), 5.0) == 1
    assert data["forms"][1]["hardness_n"] == 5.0 and data["forms"][0]["hardness_n"] == 2.0
    with pytest.raises(
        ValueError, match=r"forms.cup: no element named 'cup' \(named: plate, lid\)"
    ):
        set_in(data, parse_path("forms.cup.hardness_n"), 1.0)
    with pytest.raises(ValueError, match=r"selector \[x y\]"):
        parse_path("steps[x y].tool")


def test_a_grid_takes_every_combination_in_order_and_keys_follow_the_values(tmp_path: Path) -> None:
    experiment = Experiment(load_spec(write_spec(tmp_path, GRID)))
    variants = experiment.variants
    assert [v.params[0][1] for v in variants] == [0.03, 0.03, 0.05, 0.05, 0.07, 0.07]
    assert [v.params[1][1] for v in variants][:2] == [[0, 0, 0], [0, 0, -0.001]]
    assert experiment.axes == ["width_m", "offset_m"]
    assert len({v.key for v in variants}) == 6
    again = Experiment(load_spec(write_spec(tmp_path, GRID)))
    assert [v.key for v in again.variants] == [v.key for v in variants]
    # another base is another experiment: every key changes
    save = make_process(5)
    from visurf.tools import save_process

    save_process(tmp_path / "base.process.json", save)
    spec = load_spec(tmp_path / "spec.toml")
    other = Experiment(spec)
    assert not {v.key for v in other.variants} & {v.key for v in variants}


def test_sampling_is_seeded(tmp_path: Path) -> None:
    body = """
[sweep]
mode = "sample"
samples = 5
seed = 7

[[axes]]
path = "steps[kind=trowel].tool.width_m"
uniform = [0.03, 0.06]

[[axes]]
path = "seed"
values = [1, 2, 3]
"""
    spec = load_spec(write_spec(tmp_path, body))
    a = expand(spec, "base", ("knots",))
    b = expand(spec, "base", ("knots",))
    assert [v.params for v in a] == [v.params for v in b]
    assert all(0.03 <= v.params[0][1] < 0.06 for v in a)
    assert [v.seed for v in a] == [v.params[1][1] for v in a]
    other = load_spec(write_spec(tmp_path, body.replace("seed = 7", "seed = 8"), name="o.toml"))
    assert [v.params for v in expand(other, "base", ("knots",))] != [v.params for v in a]


def test_edits_move_loci_and_jitter_by_seed() -> None:
    process = make_process(2)
    tools = default_registry()
    moved = edited_process(
        process, [(parse_path("steps[1].loci.offset_m"), [0.0, 0.0, -0.002])], 0, tools
    )
    assert moved.steps[0].loci == process.steps[0].loci
    for new, old in zip(moved.steps[1].loci, process.steps[1].loci, strict=True):
        assert new.position_m[2] == pytest.approx(old.position_m[2] - 0.002, abs=1e-15)
    jitter = [(parse_path("steps[*].loci.jitter_m"), 0.001)]
    a = edited_process(process, jitter, 3, tools)
    b = edited_process(process, jitter, 3, tools)
    c = edited_process(process, jitter, 4, tools)
    assert a == b and a != c


@pytest.mark.parametrize(
    ("body", "where", "says"),
    [
        (
            "[[axes]]\npath = 'steps[*].tool.width_m'\nvalues = 3\n",
            "$.axes[0].values",
            "expected a non-empty array of values, got 3",
        ),
        (
            "[[axes]]\npath = 'steps[*].tool.width_m'\nvalues = [1]\nrange = {start=0, stop=1, num=2}\n",
            "$.axes[0]",
            "give exactly one of",
        ),
        (
            "[[axes]]\npath = 'steps[*].tool.width_m'\nvalue = [1]\n",
            "$.axes[0].value",
            "unknown key",
        ),
        (
            "[[axes]]\npath = 'steps[kind=curving].tool.radius_m'\nvalues = [0.02]\n",
            "$.axes[0].values[0]",
            "no element has kind = 'curving'",
        ),
        (
            "[[axes]]\npath = 'steps[kind=trowel].tool.width'\nvalues = [0.02]\n",
            "$.axes[0].values[0]",
            "unknown parameter",
        ),
        (
            "[[axes]]\npath = 'steps[kind=trowel].tool.width_m'\nvalues = [0.02, -0.01]\n",
            "$.axes[0].values[1]",
            "width",
        ),
        (
            "[[axes]]\npath = 'steps[kind=push].tool.continuity'\nvalues = [0, -1]\n",
            "$.axes[0].values[1]",
            "$.steps[1].tool.continuity: expected an integer in [0, 9], got -1",
        ),
        (
            "[[axes]]\npath = 'steps[*].loci.jitter_m'\nvalues = [-1.0]\n",
            "$.axes[0].values[0]",
            "expected a number in [0, 1]",
        ),
        (
            "[[axes]]\npath = 'steps[*].tool.width_m'\nuniform = [0.01, 0.02]\n",
            "$.axes[0]",
            'mode = "sample"',
        ),
        (
            "metrics = ['groove_depth_m', 'nope']\n[[axes]]\npath = 'seed'\nvalues = [1]\n",
            "$.metrics[1]",
            "unknown metric 'nope'",
        ),
        (
            "[[axes]]\npath = 'seed'\nvalues = [1.5]\n",
            "$.axes[0].values[0]",
            "a seed is a whole number",
        ),
    ],
)
def test_a_bad_spec_is_one_line_naming_file_and_path(
    tmp_path: Path, body: str, where: str, says: str
) -> None:
    path = write_spec(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        Experiment(load_spec(path))
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"{path}: {where}"), text
    assert says in text, text


def test_a_missing_or_broken_file_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read experiment spec"):
        load_spec(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("base = {")
    with pytest.raises(ConfigError, match="syntax error"):
        load_spec(bad)
    missing_base = write_spec(tmp_path, GRID).read_text().replace("base.process.json", "gone.json")
    (tmp_path / "gone.toml").write_text(missing_base)
    with pytest.raises(ConfigError, match="cannot read the base process"):
        Experiment(load_spec(tmp_path / "gone.toml"))


@pytest.mark.parametrize(
    ("path", "value", "where", "says"),
    [
        ("forms.plate.hardness_n", "-1.0", "$.forms[0].hardness_n", "expected a number in [0,"),
        ("tools.nobody.stiffness_n_per_m", "1.0", "tools.nobody", "no element named 'nobody'"),
        (
            "device.haptics.admittance.damping_n_s_per_m",
            "-2.0",
            "$.device.haptics.admittance.damping_n_s_per_m",
            "expected a number > 0",
        ),
        ("tools.hand.tool.width_m", "-0.01", "$.tools[0].tool.width_m", "expected a number > 0"),
    ],
)
def test_a_bad_axis_over_a_launch_base_is_one_line_in_the_launch_schemas_words(
    tmp_path: Path, path: str, value: str, where: str, says: str
) -> None:
    launch = Path(__file__).resolve().parents[1] / "data" / "push_trowel.toml"
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f"base = {{ launch = '{launch}' }}\n[[axes]]\npath = '{path}'\nvalues = [{value}]\n"
    )
    with pytest.raises(ConfigError) as err:
        Experiment(load_spec(spec))
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"{spec}: $.axes[0].values[0]: {path} = {value}: "), text
    assert where in text and says in text, text


def test_a_continuity_axis_changes_the_border_of_a_push() -> None:
    process = make_process(2)
    tools = default_registry()
    forms = [
        replay_process(
            edited_process(
                process, [(parse_path("steps[kind=push].tool.continuity"), k)], 0, tools
            ),
            tools,
        )
        for k in (0, 1)
    ]
    assert forms[0] != forms[1]


def test_a_launch_base_in_several_processes_runs_in_one() -> None:
    # the demo's launch file puts its device in a process of its own: closed loop, in
    # simulated time, every node shares the one event loop
    demo = Path(__file__).resolve().parents[2] / "configs" / "launch" / "demo.toml"
    base = LaunchBase(demo)
    assert len(parse_launch(base.data, "demo.toml").process_names()) == 2
    assert base.spec.process_names() == ("main",) and base.spec.clock == "sim"
