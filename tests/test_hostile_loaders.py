"""Generated hostile files against every loader, in process: one documented error or a result.

Whatever bytes a user hands ViSurf as a launch file, rig file, form, process or
recording, the loader either returns what it read or raises that kind's one
error class (a :class:`visurf.errors.VisurfError`) whose message names the
file; never a ``UnicodeDecodeError``, ``RecursionError``, ``KeyError``,
``TypeError`` or any other exception a user would meet as a traceback, and
never a hang (each example is bounded by the loaders' caps, and hypothesis'
deadline is off only because the machine is shared).

Inputs are drawn three ways: random bytes; the shipped, valid files with a
few bytes flipped, inserted, deleted or cut off (what a bad copy or an editor
accident leaves); and random data trees written in the kind's own syntax
(right syntax, wrong content). ``VISURF_LOADER_FUZZ_EXAMPLES`` sets the
examples per loader and way (default 40: about a minute in all); a long run::

    VISURF_LOADER_FUZZ_EXAMPLES=5000 .venv/bin/python -m pytest tests/test_hostile_loaders.py
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import visurf
from visurf import names
from visurf.drivers.canopen import load_rig
from visurf.errors import ConfigError, FormatError, RecordingError, VisurfError
from visurf.forms import flat_patch, load_form, save_form
from visurf.launch import load_launch
from visurf.messages import FormState
from visurf.recording import RecordingReader, RecordingWriter
from visurf.tools import DeformationProcess, load_process, save_process

FUZZ_EXAMPLES = int(os.environ.get("VISURF_LOADER_FUZZ_EXAMPLES", "40"))
DATA = Path(visurf.__file__).parent / "_data"

FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,  # CI runs the same bounded corpus every time
)


def _launch(path: Path) -> object:
    return load_launch(path)


#: name -> (file name, loader, the error class it must raise)
LOADERS: dict[str, tuple[str, Callable[[Path], object], type[VisurfError]]] = {
    "launch": ("demo.toml", _launch, ConfigError),
    "rig": ("rig.yaml", load_rig, ConfigError),
    "form": ("plate.json", load_form, FormatError),
    "process": ("plate.process.json", load_process, FormatError),
    "recording": ("run.mcap", lambda p: list(RecordingReader(p)), RecordingError),
}


@pytest.fixture(scope="module")
def valid(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The bytes of one valid file of every kind (the shipped ones, or written by visurf)."""
    folder = tmp_path_factory.mktemp("valid")
    plate = flat_patch(6, 5)
    save_form(folder / "plate.json", plate)
    save_process(folder / "plate.process.json", DeformationProcess(initial_form=plate))
    return {
        "launch": (DATA / "demo.toml").read_bytes(),
        "rig": (DATA / "rig.yaml").read_bytes(),
        "form": (folder / "plate.json").read_bytes(),
        "process": (folder / "plate.process.json").read_bytes(),
        "recording": _small_recording(folder),
    }


def _small_recording(folder: Path) -> bytes:
    path = folder / "run.mcap"
    plate = flat_patch(4, 4, degree=(2, 2))
    with RecordingWriter(path) as writer:
        for step in range(3):
            writer.write(
                names.form_state("plate"), FormState(0.1 * step, "plate", step, plate), 0.1 * step
            )
    return path.read_bytes()


@pytest.fixture
def place(tmp_path: Path) -> Callable[[str, bytes], Path]:
    """Write bytes as the kind's file in a folder with what it refers to (the EDS files)."""
    shutil.copytree(DATA / "eds", tmp_path / "eds", dirs_exist_ok=True)
    shutil.copy(DATA / "rig.yaml", tmp_path / "rig.yaml")

    def put(kind: str, data: bytes) -> Path:
        name = LOADERS[kind][0]
        path = tmp_path / ("hostile-" + name if kind == "launch" else name)
        path.write_bytes(data)
        return path

    return put


def _ending(kind: str, path: Path) -> None:
    """Load ``path``: a result, or the kind's error naming the file; nothing else."""
    _, loader, error = LOADERS[kind]
    try:
        loader(path)
    except error as err:
        message = str(err)
        assert path.name in message, f"{kind} error does not name the file: {message!r}"
        assert "\n" not in message.strip() or kind == "launch", message
    # any other exception propagates: hypothesis shows the input that raised it


KINDS = sorted(LOADERS)


@pytest.mark.parametrize("kind", KINDS)
@FUZZ
@given(data=st.binary(max_size=4096))
def test_random_bytes(kind: str, data: bytes, place: Callable[[str, bytes], Path]) -> None:
    _ending(kind, place(kind, data))


#: One edit of a valid file: (where 0..1, what, payload).
EDIT = st.tuples(
    st.floats(0.0, 1.0),
    st.sampled_from(["flip", "insert", "delete", "cut", "nest"]),
    st.binary(min_size=1, max_size=16),
)


def _edit(data: bytes, edit: tuple[float, str, bytes]) -> bytes:
    where, what, payload = edit
    i = min(int(where * len(data)), len(data) - 1)
    if what == "flip":
        return data[:i] + bytes([data[i] ^ payload[0]]) + data[i + 1 :]
    if what == "insert":
        return data[:i] + payload + data[i:]
    if what == "delete":
        return data[:i] + data[i + len(payload) :]
    if what == "cut":
        return data[:i]
    return data[:i] + b"[" * (40 * payload[0]) + data[i:]  # deep nesting in the middle


@pytest.mark.parametrize("kind", KINDS)
@FUZZ
@given(edits=st.lists(EDIT, min_size=1, max_size=4))
def test_a_valid_file_damaged(
    kind: str,
    edits: list[tuple[float, str, bytes]],
    valid: dict[str, bytes],
    place: Callable[[str, bytes], Path],
) -> None:
    data = valid[kind]
    for edit in edits:
        data = _edit(data, edit) or b"\x00"
    _ending(kind, place(kind, data))


SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
KEYS = st.sampled_from(
    ["system", "rig", "forms", "tools", "nodes", "degree", "knots_u", "control_points", "steps",
     "tool", "kind", "size_m", "nodes", "backend", "cycle_hz", "pdo", "id", "eds", "version", "x"]
)  # fmt: skip
TREES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(KEYS, inner, max_size=5),
    max_leaves=40,
)


def _write_tree(kind: str, tree: Any) -> bytes:
    if kind == "rig":
        return yaml.safe_dump(tree).encode()
    if kind == "launch":
        body = tree if isinstance(tree, dict) else {"x": tree}
        return "".join(_toml_entry(k, v) for k, v in body.items()).encode()
    return json.dumps(tree, allow_nan=True).encode()


def _toml_entry(key: str, value: Any) -> str:
    """One top-level entry: a table for a mapping, ``key = value`` otherwise."""
    if isinstance(value, dict):
        return f"[{key}]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in value.items())
    return f"{key} = {_toml(value)}\n"


def _toml(value: Any) -> str:
    """A TOML inline value (TOML has no null: None becomes a string)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if value == value else "nan"
    if isinstance(value, int):
        return str(value)
    return json.dumps("" if value is None else value)


@pytest.mark.parametrize("kind", ["launch", "rig", "form", "process"])
@FUZZ
@given(tree=TREES)
def test_right_syntax_wrong_content(
    kind: str, tree: Any, place: Callable[[str, bytes], Path]
) -> None:
    _ending(kind, place(kind, _write_tree(kind, tree)))
