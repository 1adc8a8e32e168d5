"""Long bus fuzz: ``python -m bench busfuzz [--quick]``.

Runs the bus-fuzz test (``tests/nodes/test_bus_fuzz.py``) with many more
generated scenarios than CI's bounded corpus: each scenario boots the closed
haptic loop on a fresh virtual bus, puts generated frames on it while the form
deforms and checks the safety invariants (no traceback, the cycle runs or the
rig is quick-stopped with the quick stop on the wire within one cycle). It is a
soak, not a speed measurement: the figures are how many scenarios ran, how
they ended and the seconds per scenario on this machine.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from typing import Any

#: Generated scenarios of a full run (CI runs 8 plus the explicit examples).
SCENARIOS = 300
QUICK_SCENARIOS = 30
_TEST = "tests/nodes/test_bus_fuzz.py"


def run(args: Any) -> dict[str, Any]:
    scenarios = QUICK_SCENARIOS if args.quick else SCENARIOS
    env = dict(os.environ, VISURF_BUS_FUZZ_EXAMPLES=str(scenarios))
    start = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            _TEST,
            "-q",
            "-p",
            "no:cacheprovider",
            "--hypothesis-show-statistics",
        ],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall_s = time.perf_counter() - start
    out = proc.stdout
    outcomes = {
        name: float(share)
        for share, name in re.findall(r"(\d+(?:\.\d+)?)%, (quick-stopped|kept running)", out)
    }
    if proc.returncode != 0:
        print(out[-4000:], file=sys.stderr)
    return {
        "suite": "busfuzz",
        "cases": {
            "closed_loop_fuzz": {
                "scenarios_generated": scenarios,
                "passed": proc.returncode == 0,
                "quick_stopped_percent": outcomes.get("quick-stopped", 0),
                "kept_running_percent": outcomes.get("kept running", 0),
                "wall_s": wall_s,
                "seconds_per_scenario": wall_s / scenarios,
            }
        },
    }
