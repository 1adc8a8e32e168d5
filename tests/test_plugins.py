"""The one plugin registry: tools, CAN backends and export formats, lazily, by entry point too."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from visurf._plugins import Registry
from visurf.drivers.canopen import HardwareBackend, backend_class, default_backends, load_rig
from visurf.errors import ConfigError, ExportError
from visurf.exports import ExportFormat, default_formats, find_format
from visurf.tools import default_registry

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

PLUGIN = """
from visurf.exports import ExportFormat

class FakeBackend:
    name = "fake"

    def __init__(self, rig, *, notifier_cycle_s, realtime_priority, **options):
        self.rig, self.options = rig, options

    def start(self): ...
    def stop(self): ...

DXF = ExportFormat("dxf", (".dxf",), "fake_plugin:write_dxf", False, "a drawing")
"""


def _installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, entry_points: str) -> None:
    """A package on sys.path whose dist-info declares ``entry_points`` (as pip installs one)."""
    (tmp_path / "fake_plugin.py").write_text(PLUGIN)
    dist = tmp_path / "fake_plugin-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-plugin\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text(entry_points)
    monkeypatch.syspath_prepend(str(tmp_path))


def test_a_registry_imports_a_path_only_when_it_is_loaded() -> None:
    code = (
        "import sys\n"
        "from visurf._plugins import Registry\n"
        "r = Registry('thing', ValueError, builtins={'x': 'json.decoder:JSONDecoder'})\n"
        "sys.modules.pop('json.decoder', None); sys.modules.pop('json', None)\n"
        "assert 'json.decoder' not in sys.modules and r.names() == ('x',)\n"
        "assert r.load('x').__name__ == 'JSONDecoder' and 'json.decoder' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_unknown_names_and_bad_paths_are_the_kinds_own_errors() -> None:
    registry: Registry[object] = Registry("gadget", ConfigError, builtins={"a": "os:sep"})
    with pytest.raises(ConfigError, match="unknown gadget 'b'; known: a"):
        registry.load("b")
    with pytest.raises(ConfigError, match="lower-case"):
        registry.load("B")
    registry.register("ghost", "no_such_module_here:thing")
    with pytest.raises(ConfigError, match="gadget 'ghost': cannot import"):
        registry.load("ghost")


def test_backends_and_export_formats_come_from_entry_points(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _installed(
        tmp_path,
        monkeypatch,
        "[visurf.can_backends]\nfake = fake_plugin:FakeBackend\n"
        "[visurf.exports]\ndxf = fake_plugin:DXF\n",
    )
    assert "fake" in default_backends()
    assert backend_class("fake").__name__ == "FakeBackend"
    assert "fake" not in default_backends(entry_points=False)
    formats = default_formats()
    assert find_format("plan.dxf", formats=formats).summary == "a drawing"
    assert find_format("x", "DXF", formats=formats).writer == "fake_plugin:write_dxf"
    with pytest.raises(ExportError, match="unknown export format 'dxf'"):
        find_format("x", "dxf", formats=default_formats(entry_points=False))


def test_every_backend_takes_the_drivers_thread_settings_no_class_name_check() -> None:
    rig = load_rig(CONFIGS / "rig.yaml")
    built = {
        name: backend_class(name)(rig, notifier_cycle_s=0.02, realtime_priority=None)
        for name in default_backends(entry_points=False).names()
    }
    assert set(built) == {"sim", "canopen"}
    assert built["sim"].sim.notifier_cycle_s == 0.02  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="takes no options"):
        HardwareBackend(rig, notifier_cycle_s=0.02, realtime_priority=None, hand=None)


def test_an_entry_point_that_is_not_an_export_format_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _installed(tmp_path, monkeypatch, "[visurf.exports]\nbad = fake_plugin:FakeBackend\n")
    with pytest.raises(ExportError, match=r"export format 'bad': .* is not an ExportFormat"):
        default_formats().load("bad")
    assert isinstance(default_formats().load("iges"), ExportFormat)
    assert "push" in default_registry(entry_points=False)


def test_a_ctrl_c_during_a_held_block_is_raised_after_it_whole() -> None:
    """A library that swallows every exception while it imports cannot eat the Ctrl-C."""
    from visurf._plugins import interrupts_held

    swallowed = []
    with pytest.raises(KeyboardInterrupt), interrupts_held():
        try:  # what trimesh does around its optional imports
            signal.raise_signal(signal.SIGINT)
            ran_on = True
        except BaseException as err:
            swallowed.append(err)
        assert ran_on and swallowed == []  # the block went on
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    with interrupts_held():  # no Ctrl-C: nothing raised
        pass
