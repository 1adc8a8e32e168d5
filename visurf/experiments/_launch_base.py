"""A launch file as an experiment's base: run closed loop in simulated time, once per variant.

Every variant runs the whole system as ``visurf launch`` would, but on a
:class:`~visurf.actors.SimClock` and in one process (the base sets
``system.clock = "sim"``, drops the nodes' ``process`` keys and ``[record]``:
a task writes nothing): the scripted hand on the
simulated rig in lockstep, the CANopen master stepped once per simulated
period, the haptic loop in its cycle, the tool and form nodes, and no wall
clock anywhere, so the same variant gives the same form bit for bit.

An axis path addresses the launch file's data; in a list a plain key names
the element by its ``id`` or ``name``::

    forms.plate.hardness_n                  the form "plate"
    tools.hand.stiffness_n_per_m            the tool node "hand"
    params."/hand/stiffness_n_per_m"        a preset parameter (wins over the node's default)
    device.haptics.admittance.damping_n_s_per_m
    device.events[0].tool.radius_m
    seed                                    the simulated rig's sensor-noise seed

Each edited file is checked by :func:`visurf.launch.parse_launch`, so a bad
value is refused with the launch schema's own words before anything runs.
The variant's form is the first form of the file; its process is the
deformations the form node applied, in order (it replays to the form).
"""

from __future__ import annotations

import asyncio
import copy
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from visurf import names
from visurf.actors import SimClock
from visurf.drivers.canopen import load_rig
from visurf.errors import ConfigError
from visurf.experiments._outcome import ContactTrace
from visurf.experiments._paths import Token, parse_path, set_in
from visurf.experiments._spec import SEED_PATH
from visurf.forms import BSplineCurve, BSplineSurface, as_form
from visurf.launch import LaunchSpec, make_form, parse_launch, read_launch_data, run_launch
from visurf.messages import Contact, DeformRejected, DeformRequest, ForceCommand, FormState
from visurf.tools import DeformationProcess, Locus, ProcessStep, ToolRegistry


def edited_launch(
    data: Mapping[str, Any],
    edits: Sequence[tuple[tuple[Token, ...], Any]],
    *,
    source: str,
    folder: Path,
    registry: ToolRegistry | None = None,
) -> LaunchSpec:
    """The launch file's data with the edits, checked, in simulated time and recording nothing.

    Raises:
        ConfigError: a value the launch schema refuses (names the key's path).
        ValueError: a path that selects nothing.
    """
    edited = copy.deepcopy(dict(data))
    edited.pop("record", None)
    for tokens, value in edits:
        if tokens == parse_path(SEED_PATH):
            if not isinstance(edited.get("device"), dict):
                raise ValueError(
                    "seed sets the simulated rig's seed: the launch file has no [device]"
                )
            edited["device"]["seed"] = value
        else:
            set_in(edited, tokens, value)
    system = edited.setdefault("system", {})
    if isinstance(system, dict):
        system["clock"] = "sim"
    _one_process(edited)
    return parse_launch(edited, source, registry, folder=folder)


def _one_process(data: dict[str, Any]) -> None:
    """Every node in one process: simulated time is one event loop's clock.

    A launch file may split its nodes into processes (``process = "device"``);
    run closed loop, the device, the tool and form nodes step on one
    :class:`~visurf.actors.SimClock`, so their ``process`` keys (and the
    processes' endpoints) are dropped.
    """
    data.pop("processes", None)
    for section in ("forms", "tools", "scripted"):
        for node in data.get(section) or ():
            if isinstance(node, dict):
                node.pop("process", None)
    device = data.get("device")
    if isinstance(device, dict):
        device.pop("process", None)


class _Collector:
    """Taps a run's messages: the form's applied deformations, the contact, the force."""

    def __init__(self, form_id: str, cycle_s: float) -> None:
        self.form_id = form_id
        self.cycle_s = cycle_s
        self.first: FormState | None = None
        self.requests: list[DeformRequest] = []
        self.refused = 0
        self.contact: Contact | None = None
        self.rows: list[tuple[float, float, float, bool]] = []
        self.last_s = 0.0

    def tap(self, topic: names.Topic[Any], msg: Any) -> None:
        if isinstance(msg, ForceCommand):
            c = self.contact
            touching = c is not None and c.in_contact
            pen = float(c.penetration_m) if touching and c is not None else 0.0
            force = math.sqrt(sum(f * f for f in msg.force_n))
            self.rows.append((self.cycle_s, pen, force, touching))
            self.last_s = max(self.last_s, float(msg.stamp_s))
        elif isinstance(msg, Contact):
            self.contact = msg
        elif isinstance(msg, FormState) and msg.form_id == self.form_id and self.first is None:
            self.first = msg
        elif (
            isinstance(msg, DeformRequest)
            and msg.form_id == self.form_id
            and topic.name.endswith("/deform_requests")
        ):
            self.requests.append(msg)
        elif isinstance(msg, DeformRejected) and msg.form_id == self.form_id:
            self.refused += 1
            if self.requests and self.requests[-1].seq == msg.seq:
                self.requests.pop()  # the form publishes a refusal right after the request

    def process(self, initial: BSplineCurve | BSplineSurface) -> DeformationProcess:
        """The applied deformations as a process, a step per run of one tool spec."""
        steps: list[ProcessStep] = []
        spec: Any = None
        loci: list[Locus] = []
        for req in self.requests:
            if spec is not None and req.tool != spec:
                steps.append(ProcessStep(msgspec.to_builtins(spec), tuple(loci)))
                loci = []
            spec = req.tool
            loci.append(Locus(req.position_m, req.orientation_xyzw, req.stamp_s))
        if spec is not None:
            steps.append(ProcessStep(msgspec.to_builtins(spec), tuple(loci)))
        tol = self.first.compaction_tol_m if self.first is not None else 0.0
        return DeformationProcess(initial, tuple(steps), tol)


@dataclass(frozen=True, slots=True)
class Closed:
    """A closed-loop run in simulated time.

    Attributes:
        initial_form: the form before the run.
        form: the form after it.
        process: the deformations applied (replays to ``form``).
        contacts: the contact, cycle by cycle.
        applied: deformations applied.
        refused: deformations the form refused.
        sim_time_s: simulated seconds the run covered.
    """

    initial_form: BSplineCurve | BSplineSurface
    form: BSplineCurve | BSplineSurface
    process: DeformationProcess
    contacts: ContactTrace
    applied: int
    refused: int
    sim_time_s: float


def run_closed_loop(spec: LaunchSpec, registry: ToolRegistry) -> Closed:
    """Run ``spec`` in simulated time and collect what the metrics need.

    Raises:
        RuntimeError: the run did not end as it should (a device fault, the cap).
    """
    form_spec = spec.forms[0]
    initial = make_form(form_spec, spec.source)
    cycle_s = load_rig(spec.device.rig).cycle_s if spec.device is not None else 0.0
    collector = _Collector(form_spec.id, cycle_s)
    result = asyncio.run(
        run_launch(
            spec,
            clock=SimClock(),
            registry=registry,
            on_started=lambda system: system.bus.add_tap(collector.tap),
        )
    )
    problem = result.problem()
    if problem is not None:
        raise RuntimeError(problem)
    final = as_form(result.forms[form_spec.id].form)
    return Closed(
        initial,
        final,
        collector.process(initial),
        ContactTrace.of(collector.rows),
        len(collector.requests),
        collector.refused,
        collector.last_s,
    )


class LaunchBase:
    """A launch file as the base of an experiment (closed loop, simulated time).

    Args:
        path: the launch file.

    Raises:
        ConfigError: the file cannot be read or is invalid, or has no form.
    """

    kind = "launch"

    def __init__(self, path: Path) -> None:
        self.data, self.path = read_launch_data(path)
        self.spec = edited_launch(self.data, (), source=self.path.name, folder=self.path.parent)
        if self.spec.device is None:
            raise ConfigError(
                f"{self.path}: a closed-loop base needs a [device] with a scripted hand "
                "(the simulated rig); use a process base to replay loci"
            )
        digest = hashlib.sha256(self.path.read_bytes())
        rig = Path(self.spec.device.rig)
        for extra in (rig, *(Path(f.file) for f in self.spec.forms if f.file)):
            try:
                digest.update(extra.read_bytes())
            except OSError as err:
                raise ConfigError(
                    f"{self.path}: cannot read {extra}: {err.strerror or err}"
                ) from err
        self.digest = digest.hexdigest()
        self.initial_form = make_form(self.spec.forms[0], self.spec.source)

    def check(self, edits: Sequence[tuple[tuple[Token, ...], Any]], registry: ToolRegistry) -> None:
        """Refuse edits the launch schema refuses.

        Raises:
            ValueError: naming the launch file, the key's path and the reason.
        """
        edited_launch(
            self.data, edits, source=self.path.name, folder=self.path.parent, registry=registry
        )
