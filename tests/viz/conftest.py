"""Fixtures for the viz tests: one headless canvas for the whole session.

vispy's EGL backend never frees a canvas, so making one per test would leak
memory; every rendering test draws on the same :class:`OffscreenRenderer`.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from viz_helpers import HEIGHT, WIDTH

from visurf.errors import DisplayError


@pytest.fixture(scope="session")
def renderer() -> Iterator[object]:
    from visurf.viz import OffscreenRenderer

    try:
        rnd = OffscreenRenderer((WIDTH, HEIGHT), samples=40)
    except DisplayError as err:  # pragma: no cover - only on a machine without Mesa EGL
        pytest.skip(f"headless rendering unavailable: {err}")
    yield rnd
    rnd.close()


@pytest.fixture
def view(renderer: object) -> Iterator[object]:
    """The shared FormView, cleared, with the HUD hidden (geometry tests)."""
    fv = renderer.view  # type: ignore[attr-defined]
    fv.clear()
    fv.control_net = False
    fv.hud.visible = False
    yield fv
    fv.hud.visible = True
    fv.control_net = False
    fv.clear()
