"""Launch file validation: unknown keys and wrong types name the file, key and reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from visurf.errors import ConfigError
from visurf.launch import load_launch, parse_launch

REPO = Path(__file__).resolve().parents[2]

MINIMAL = {
    "forms": [{"id": "plate", "shape": {"kind": "flat_patch", "n_u": 8, "n_v": 8}}],
    "tools": [{"name": "hand", "tool": {"kind": "push"}, "forms": ["plate"]}],
    "scripted": [
        {
            "name": "script",
            "waypoints": [
                {"t_s": 0.0, "position_m": [0, 0, 0.1]},
                {"t_s": 1.0, "position_m": [0, 0, -0.01]},
            ],
        }
    ],
}


def with_(path: list[object], value: object) -> dict[str, object]:
    import copy

    data = copy.deepcopy(MINIMAL)
    node: object = data
    for key in path[:-1]:
        node = node[key]  # type: ignore[index]
    node[path[-1]] = value  # type: ignore[index]
    return data


def test_minimal_file_parses_with_defaults() -> None:
    spec = parse_launch(MINIMAL, "x.toml")
    assert spec.clock == "wall" and spec.strategy == "restart" and spec.max_restarts == 3
    assert spec.tools[0].stiffness_n_per_m == 1000.0
    assert spec.scripted[0].waypoints[1].orientation_xyzw == (0.0, 0.0, 0.0, 1.0)
    # compaction with the default tolerance, no memory bound on the history
    assert spec.forms[0].compaction_tol_m is None and spec.forms[0].history_limit_mb is None


def test_form_compaction_and_history_budget_are_read() -> None:
    data = with_(["forms", 0, "compaction_tol_m"], 0)
    data["forms"][0]["history_limit_mb"] = 25  # type: ignore[index]
    form = parse_launch(data, "x.toml").forms[0]
    assert form.compaction_tol_m == 0.0 and form.history_limit_mb == 25.0


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            ["tools", 0, "stiffnes_n_per_m"],
            5.0,
            r"x\.toml: \$\.tools\[0\]\.stiffnes_n_per_m: unknown key \(allowed here: name,",
        ),
        (
            ["tools", 0, "stiffness_n_per_m"],
            "hard",
            r"x\.toml: \$\.tools\[0\]\.stiffness_n_per_m: expected a number in \[0, 100000000\], "
            r"got \"hard\"$",
        ),
        (
            ["tools", 0, "forms"],
            ["lid"],
            r"\$\.tools\[0\]\.forms: unknown form 'lid'; declared forms: plate",
        ),
        (
            ["forms", 0, "hardness_n"],
            -1,
            r"\$\.forms\[0\]\.hardness_n: expected a number in \[0, 100000\], got -1",
        ),
        (
            ["forms", 0, "compaction_tol_m"],
            -1e-9,
            r"\$\.forms\[0\]\.compaction_tol_m: expected a number in \[0, 1\], got -1e-09",
        ),
        (
            ["forms", 0, "compaction_tol_m"],
            "tiny",
            r"\$\.forms\[0\]\.compaction_tol_m: expected a number in \[0, 1\], got \"tiny\"",
        ),
        (
            ["forms", 0, "history_limit_mb"],
            0,
            r"\$\.forms\[0\]\.history_limit_mb: expected a number > 0 and <= 1000000, got 0",
        ),
        (
            ["scripted", 0, "rate_hz"],
            True,
            r"\$\.scripted\[0\]\.rate_hz: expected a number > 0 and <= 10000, got true",
        ),
        (
            ["scripted", 0, "waypoints", 1, "t_s"],
            0.0,
            r"\$\.scripted\[0\]\.waypoints\[1\]\.t_s: must be later",
        ),
        (
            ["scripted", 0, "waypoints", 0, "position_m"],
            [0, 0],
            r"\$\.scripted\[0\]\.waypoints\[0\]\.position_m: expected an array of 3 numbers",
        ),
        (
            ["system"],
            {"clock": "sundial"},
            r"\$\.system\.clock: expected \"sim\" or \"wall\", got \"sundial\"",
        ),
        (["system"], {"supervision": {"strategy": "pray"}}, r"system\.supervision\.strategy"),
        (
            ["tools", 0, "forms"],
            [],
            r"\$\.tools\[0\]\.forms: expected a non-empty array of strings, got \[\]",
        ),
        (["bogus"], 1, r"x\.toml: \$\.bogus: unknown key"),
    ],
)
def test_bad_values_are_rejected_naming_key(
    path: list[object], value: object, message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_launch(with_(path, value), "x.toml")


def test_form_needs_exactly_one_source() -> None:
    with pytest.raises(ConfigError, match="exactly one of 'shape'"):
        parse_launch(with_(["forms", 0, "file"], "plate.json"), "x.toml")


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("forms = [ {id = 'a'\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML, syntax error"):
        load_launch(bad)
    with pytest.raises(ConfigError, match="cannot read launch file"):
        load_launch(tmp_path / "missing.toml")
    other = tmp_path / "x.ini"
    other.write_text("")
    with pytest.raises(ConfigError, match=r"not '\.ini'"):
        load_launch(other)


def test_yaml_is_parsed_safely(tmp_path: Path) -> None:
    evil = tmp_path / "evil.yaml"
    evil.write_text("forms: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match=r"not valid YAML: .*python/object/apply"):
        load_launch(evil)


def test_shipped_launch_files_are_valid() -> None:
    files = sorted((REPO / "configs" / "launch").glob("*.toml"))
    assert files, "configs/launch/*.toml must exist"
    for f in files:
        spec = load_launch(f)
        assert spec.forms and (spec.scripted or spec.device)  # a pose source
    # the name without suffix resolves too, as `visurf launch configs/launch/<name>` does
    assert load_launch(files[0].with_suffix("")).source == str(files[0])


def test_every_bad_file_gets_one_line_naming_file_path_and_reason(tmp_path: Path) -> None:
    demo = (REPO / "configs" / "launch" / "demo.toml").read_text(encoding="utf-8")
    bad = tmp_path / "demo.toml"
    bad.write_text(demo.replace("stiffness_n_per_m = 1000.0", 'stiffness_n_per_m = "x"'))
    with pytest.raises(ConfigError) as info:
        load_launch(bad)
    assert str(info.value) == (
        f'{bad}: $.tools[0].stiffness_n_per_m: expected a number in [0, 100000000], got "x"'
    )
    cases = [
        (
            ["tools", 0, "tool"],
            {"kind": "push", "size_m": "big"},
            r"\$\.tools\[0\]\.tool\.size_m: expected a number > 0 and <= 10, got \"big\"",
        ),
        (
            ["tools", 0, "tool"],
            {"kind": "pushh"},
            r"\$\.tools\[0\]\.tool: unknown tool kind 'pushh'; known: ",
        ),
        (
            ["tools", 0, "tool"],
            {"kind": "push", "size_m": -1.0},
            r"\$\.tools\[0\]\.tool\.size_m: expected a number > 0 and <= 10, got -1\.0",
        ),
        (
            ["record"],
            {"path": "r.mcap", "topics": ["/form/plate/state"]},
            r"\$\.record\.topics\[0\]: no topic named '/form/plate/state'; did you mean",
        ),
        (
            ["forms", 0, "id"],
            "a/b",
            r"\$\.forms\[0\]\.id: expected a non-empty name without '/', got \"a/b\"",
        ),
        (
            ["params"],
            {"/plate/x": [1]},
            r"\$\.params\['/plate/x'\]: expected a number, string or boolean",
        ),
    ]
    for path, value, message in cases:
        with pytest.raises(ConfigError, match=message) as info:
            parse_launch(with_(path, value), "x.toml")
        assert "\n" not in str(info.value)


def test_a_record_table_names_declared_topics() -> None:
    spec = parse_launch(with_(["record"], {"path": "r.mcap", "topics": ["/device/pose"]}), "x.toml")
    assert spec.record is not None and [t.name for t in spec.record.topics] == ["/device/pose"]
