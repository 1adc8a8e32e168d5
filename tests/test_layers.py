"""The import graph: public faces only between packages, and no import against the layers.

In the spirit of trio's ``test_exports``: the source is parsed (every import,
also those inside functions and under ``TYPE_CHECKING``) rather than trusted.

* A module ``visurf.<pkg>._x`` is private to ``<pkg>``: only modules of
  ``<pkg>`` (and its subpackages) import it. Tests may reach the internals of
  the package whose folder they are in (``tests/tools`` tests
  ``visurf.tools._collide``: white-box tests of a package live beside its
  other tests), never another package's; bench and the examples use public
  faces only. The root's own helpers (``visurf._atomic``, ``_plugins``,
  ``_schema``) are the bottom layer every package builds on.
* Packages are layered (:data:`LAYERS`); a package imports only packages of
  a lower layer, never one of its own layer or above, so the graph between
  packages has no circle.
"""

from __future__ import annotations

import ast
import importlib
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Layer of every package, lowest first. A package may import only packages
#: of a strictly lower layer (siblings in one layer do not import each other):
#: errors/messages/names/typing and the root helpers < forms < tools, exports,
#: drawing < actors, drivers.canopen < drivers.haptics < nodes, foxglove
#: < recording < transport < launch < viz < experiments < cli. The drivers sit beside the actor
#: runtime: they never import it.
LAYERS: dict[str, int] = {
    "visurf": 0,  # the root: errors, messages, names, typing, _atomic, _plugins, _schema
    "visurf.forms": 1,
    "visurf.tools": 2,
    "visurf.exports": 2,
    "visurf.drawing": 2,
    "visurf.actors": 3,
    "visurf.drivers.canopen": 3,
    "visurf.drivers": 3,
    "visurf.drivers.haptics": 4,
    "visurf.nodes": 5,
    "visurf.foxglove": 5,
    "visurf.recording": 6,
    "visurf.transport": 7,
    "visurf.launch": 8,
    "visurf.viz": 9,
    "visurf.experiments": 10,
    "visurf.cli": 11,
    "visurf.__main__": 12,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, text: str | None = None) -> Iterator[tuple[str, int]]:
    """Every module ``path`` imports, with the line; ``from p import _x`` names ``p._x`` too.

    Args:
        path: the module's file (its place in the repository gives its package).
        text: its source, if not the file's.
    """
    source = path.read_text(encoding="utf-8") if text is None else text
    tree = ast.parse(source, filename=str(path))
    package = (
        _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    )
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            yield module, node.lineno
            for alias in node.names:
                if alias.name.startswith("_"):
                    yield f"{module}.{alias.name}", node.lineno


def _sources(*folders: str) -> list[Path]:
    return sorted(p for folder in folders for p in (REPO / folder).rglob("*.py"))


def _owner_of_private(module: str) -> str | None:
    """The package ``visurf.<pkg>._x...`` is private to, or None for a public module."""
    parts = module.split(".")
    if parts[0] != "visurf":
        return None
    for i, part in enumerate(parts[1:], start=1):
        if part.startswith("_") and part != "__main__":
            owner = ".".join(parts[:i])
            return None if owner == "visurf" else owner  # root helpers: everyone's bottom layer
    return None


def _package_of(module: str) -> str:
    """The package of :data:`LAYERS` a module belongs to (its longest prefix there)."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        private = any(p.startswith("_") for p in parts[1:n]) and candidate != "visurf.__main__"
        if candidate in LAYERS and candidate != "visurf" and not private:
            return candidate
    return "visurf"


def _test_mirror(path: Path) -> str:
    """The package a test file's folder mirrors: ``tests/drivers/canopen`` -> visurf.drivers.canopen."""
    folder = path.relative_to(REPO / "tests").parent.parts
    return ".".join(("visurf", *folder))


def test_no_module_imports_another_packages_private_module() -> None:
    offences = []
    for path in _sources("visurf", "tests", "bench", "examples"):
        rel = path.relative_to(REPO)
        here = _module_name(path)
        for module, line in _imports(path):
            owner = _owner_of_private(module)
            if owner is None:
                continue
            if rel.parts[0] == "visurf":
                allowed = here == owner or here.startswith(owner + ".")
            elif rel.parts[0] == "tests":
                mirror = _test_mirror(path)
                allowed = owner == mirror or owner.startswith(mirror + ".")
            else:  # bench, examples: the public faces only
                allowed = False
            if not allowed:
                offences.append(f"{rel}:{line}: imports {module} (private to {owner})")
    assert offences == [], "\n".join(offences)


def test_no_import_against_the_layers_and_no_circle() -> None:
    offences = []
    edges: dict[str, set[str]] = {}
    for path in _sources("visurf"):
        here = _module_name(path)
        mine = _package_of(here)
        assert mine in LAYERS, f"{here}: add its package to LAYERS"
        for module, line in _imports(path):
            if not module.startswith("visurf"):
                continue
            theirs = _package_of(module)
            if theirs == mine or (mine == "visurf" and theirs == "visurf"):
                continue
            edges.setdefault(mine, set()).add(theirs)
            if LAYERS[theirs] >= LAYERS[mine]:
                offences.append(
                    f"{path.relative_to(REPO)}:{line}: {mine} (layer {LAYERS[mine]}) imports "
                    f"{module} of {theirs} (layer {LAYERS[theirs]})"
                )
    assert offences == [], "\n".join(offences)
    # with every edge going down, the graph between packages is acyclic; say so directly too
    seen: set[str] = set()

    def visit(pkg: str, stack: tuple[str, ...]) -> None:
        assert pkg not in stack, f"import circle: {' -> '.join((*stack, pkg))}"
        if pkg in seen:
            return
        seen.add(pkg)
        for dep in edges.get(pkg, ()):
            visit(dep, (*stack, pkg))

    for pkg in edges:
        visit(pkg, ())


def test_the_checks_see_what_they_must_refuse() -> None:
    """What the two checks above read: private imports across packages, upward imports."""
    probe = REPO / "visurf" / "tools" / "_probe.py"  # not written: its text is given
    text = (
        "from visurf.forms._basis import multiplicity\n"
        "def later():\n    import visurf.cli\n"
        "from ..forms import _kernels\n"
        "from . import _push\n"
    )
    imports = set(_imports(probe, text))
    assert {("visurf.forms._basis", 1), ("visurf.cli", 3), ("visurf.forms._kernels", 4)} <= imports
    assert ("visurf.tools._push", 5) in imports  # relative, within the package
    assert _owner_of_private("visurf.forms._basis") == "visurf.forms"
    assert _owner_of_private("visurf._atomic") is None  # the root's helpers are for everyone
    assert _package_of("visurf.drivers.canopen._sim._rig") == "visurf.drivers.canopen"
    assert LAYERS[_package_of("visurf.cli._demo")] > LAYERS[_package_of("visurf.tools._push")]
    assert (
        _test_mirror(REPO / "tests" / "drivers" / "canopen" / "test_x.py")
        == "visurf.drivers.canopen"
    )


@pytest.mark.parametrize(
    "package",
    sorted(p for p in LAYERS if p not in ("visurf", "visurf.__main__")),
)
def test_every_package_lists_its_public_names(package: str) -> None:
    module = importlib.import_module(package)
    names = getattr(module, "__all__", None)
    assert isinstance(names, list), f"{package} has no __all__"
    assert names or package == "visurf.drivers", f"{package}.__all__ is empty"
    assert len(set(names)) == len(names), f"{package}.__all__ repeats a name"
    for name in names:
        assert getattr(module, name, None) is not None, f"{package}.__all__ names missing {name!r}"
    for name in names:
        obj = getattr(module, name)
        origin = getattr(obj, "__module__", package) or package
        if isinstance(obj, type) and origin.startswith("visurf."):
            # a public class comes from its own package, not from another's private module
            owner = _owner_of_private(origin)
            assert owner is None or owner == package or owner.startswith(package + "."), (
                f"{package}.{name} comes from {origin}"
            )
