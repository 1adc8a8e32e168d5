"""Assertions shared by the tool tests."""

from __future__ import annotations

import json
from typing import Any

from visurf.tools import default_registry


def assert_spec_round_trips(tool: Any, kind: str) -> None:
    """``tool.spec()`` survives JSON, rebuilds an equal tool, and the registry makes it too."""
    spec = json.loads(json.dumps(tool.spec()))
    assert spec["kind"] == kind
    rebuilt = type(tool)(**{k: v for k, v in spec.items() if k != "kind"})
    assert rebuilt == tool and rebuilt.spec() == tool.spec()
    # the registry builds it from the spec by its lazy import path
    assert default_registry().make(spec) == tool
