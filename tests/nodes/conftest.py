"""Fixtures of the haptics tests; the closed-loop harness is in ``haptics_rig``."""

from __future__ import annotations

import canopen
import pytest


@pytest.fixture(autouse=True)
def _quick_notifier(monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep canopen's Notifier receive timeout low so every disconnect is quick."""
    monkeypatch.setattr(canopen.Network, "NOTIFIER_CYCLE", 0.02)
