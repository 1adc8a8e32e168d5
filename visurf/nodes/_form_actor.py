"""The form actor: owns one form, deforms it on request, keeps undo/redo, persists.

Paper, section 3 (merit 3): a tool that collides with a form sends the form a
message telling it how to deform; the form deforms itself. Requests are
applied one at a time in arrival order and all-or-nothing: the form is an
immutable value that is replaced only after the tool's deforming function
returned a complete new form, so neither a refused request
(:class:`~visurf.errors.DeformationError`, reported on
``/forms/<id>/rejected``) nor a crash of any tool actor can leave it half
changed. Every change (deform, undo, redo, restore) publishes a
:class:`~visurf.messages.FormState` with ``version + 1``.

Each request received is also published on ``/forms/<id>/deform_requests``
*in the order applied*, which is what a recording replays to reproduce the
final form bit for bit.

After each applied deformation the actor compacts the form: the knots of the
deformed region's support that the new shape does not need within
``compaction_tol_m`` are removed (:func:`visurf.tools.compact_deformed`),
here in the actor's own task, never on a device's cycle thread. So a long
session's knot vectors, and the cost of each push, stay bounded. The history
keeps deltas, bounded by ``history_limit`` steps and ``history_limit_mb``.
"""

from __future__ import annotations

import json
import logging
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from visurf import names
from visurf._atomic import write_json_atomically
from visurf.actors import Actor, OverflowPolicy, SimClock
from visurf.errors import DeformationError, FormatError
from visurf.forms import default_tolerance_m, form_from_dict
from visurf.forms.lowlevel import check_tolerance
from visurf.messages import (
    DeformRejected,
    DeformRequest,
    DeformUnchanged,
    FormState,
    RedoRequest,
    RestoreFormRequest,
    SaveFormRequest,
    UndoRequest,
)
from visurf.nodes._offload import DeformWorker, deform_step, warm_step
from visurf.nodes._warmup import WarmUp
from visurf.tools import History, Locus, ToolRegistry, ToolSpec, default_registry, reuse_samples

logger = logging.getLogger(__name__)

STATE_FORMAT = "visurf.form_actor_state"
STATE_VERSION = 1
DEFAULT_HARDNESS_N = 2.0


class FormActor(Actor):
    """Owns one form.

    Handles :class:`DeformRequest` (reply: the new :class:`FormState`, or a
    :class:`DeformRejected`), :class:`UndoRequest` / :class:`RedoRequest`
    (reply: the current state), :class:`SaveFormRequest` (reply: the path
    written) and :class:`RestoreFormRequest` (reply: the new state).

    Args:
        form_id: the form's name (topics and parameters derive from it).
        form: the initial form (``BSplineCurve`` or ``BSplineSurface``).
        registry: the :class:`visurf.tools.ToolRegistry` that builds tools from
            specs (default: ``visurf.tools.default_registry()``); give the tool
            actors the same one, and each tool is built once.
        history_limit: how many states undo can reach back.
        hardness_n: default of the ``/forms/<id>/hardness_n`` parameter.
        mailbox_capacity: mailbox size; the policy is ``block``, so senders
            wait rather than lose a deform request.
        history_limit_mb: most megabytes the history may hold, or None.
        compaction_tol_m: how far knot removal after a deformation may move
            the form, metres; None for 1e-9 of the initial form's size
            (:func:`visurf.forms.default_tolerance_m`), 0 for no compaction.
        offload: run each deforming step (the tool's deformation and the
            compaction) in a worker process (:class:`visurf.nodes._offload.DeformWorker`),
            so a device's cycle thread in this process does not wait for it;
            the result is the same bit for bit. The registry must pickle.
            Under a :class:`~visurf.actors.SimClock` the steps stay in process
            (simulated time would run on while the worker computes).
        version: the version of ``form`` (a node resumed from a published
            state goes on counting from there).

    Attributes:
        compaction_tol_m: the tolerance in use (0: none), metres.
        removed_knots: knots compaction removed so far.
        compaction_deviation_m: the largest move a compaction made (its bound), metres.
        compaction_s: time spent compacting so far, seconds (wall clock).
    """

    expected_errors = (FormatError, OSError)

    def __init__(
        self,
        form_id: str,
        form: Any,
        registry: ToolRegistry | None = None,
        history_limit: int = 100,
        hardness_n: float = DEFAULT_HARDNESS_N,
        mailbox_capacity: int = 1024,
        history_limit_mb: float | None = None,
        compaction_tol_m: float | None = None,
        offload: bool = False,
        version: int = 0,
    ) -> None:
        super().__init__(
            names.form_node(form_id),
            mailbox_capacity=mailbox_capacity,
            overflow=OverflowPolicy.BLOCK,
        )
        if history_limit < 1:
            raise ValueError(f"history_limit must be >= 1, got {history_limit}")
        self.compaction_tol_m = (
            default_tolerance_m(form)
            if compaction_tol_m is None
            else check_tolerance(compaction_tol_m)
        )
        self.removed_knots = 0
        self.compaction_deviation_m = 0.0
        self.compaction_s = 0.0
        self.form_id = form_id
        self.registry = registry if registry is not None else default_registry()
        self.history = History(limit=history_limit, initial=form, limit_mb=history_limit_mb)
        self.version = version
        self.region: tuple[tuple[float, float], ...] = ()
        self.hardness_n = hardness_n
        self.rejected_count = 0
        self._state_topic = names.form_state(form_id)
        self._rejected_topic = names.form_rejected(form_id)
        self._unchanged_topic = names.form_unchanged(form_id)
        self._echo_topic = names.form_deform_requests(form_id)
        self._service = names.form_deform_service(form_id)
        self._hardness = names.hardness(form_id)
        self.offload = offload
        self._worker: DeformWorker | None = None

    @property
    def form(self) -> Any:
        """The current form."""
        return self.history.current

    def snapshot(self, stamp_s: float | None = None) -> FormState:
        """The current state as a message."""
        stamp = self.clock.now_s() if stamp_s is None else stamp_s
        return FormState(
            stamp, self.form_id, self.version, self.form, self.region, self.compaction_tol_m
        )

    async def on_start(self) -> None:
        """Declare the hardness parameter, serve ``/forms/<id>/deform`` and publish the state.

        Runs again after a restart; the form is kept (it is never half changed).
        """
        self.system.params.declare(self._hardness, self.hardness_n)
        if not self.system.services.served(self._service):
            self.system.services.advertise(self._service, self)
        # a simulated clock would jump ahead while the worker computes: in process then
        if self.offload and self._worker is None and not isinstance(self.clock, SimClock):
            self._worker = DeformWorker(self.registry)
        self.publish(self._state_topic, self.snapshot())

    async def on_stop(self) -> None:
        """Stop serving and the worker process; the form stays in memory for the caller."""
        self.system.services.withdraw(self._service)
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def _changed(self, region: tuple[tuple[float, float], ...]) -> FormState:
        self.version += 1
        self.region = region
        state = self.snapshot()
        self.publish(self._state_topic, state)
        return state

    def _reject(self, req: DeformRequest, reason: str) -> DeformRejected:
        self.rejected_count += 1
        logger.warning("form %s: deform request %d refused: %s", self.form_id, req.seq, reason)
        out = DeformRejected(req.stamp_s, self.form_id, req.seq, reason)
        self.publish(self._rejected_topic, out)
        return out

    async def _deform(self, req: DeformRequest) -> FormState | DeformRejected:
        self.publish(self._echo_topic, req)
        if req.form_id != self.form_id:
            return self._reject(req, f"request is for form {req.form_id!r}, not {self.form_id!r}")
        before = self.form
        try:
            spec = self.registry.spec(req.tool)  # a bad spec is refused here, in any case
            tool = self.registry.make(spec)  # built once per spec, for every actor
            locus = Locus(tuple(req.position_m), tuple(req.orientation_xyzw), req.stamp_s)  # type: ignore[arg-type]
            result, compaction, seconds = await self._step(tool, spec, before, locus)
        except (DeformationError, ValueError, TypeError, KeyError) as err:
            # a bad tool spec or a deformation that cannot be applied: the form stays
            return self._reject(req, f"{type(err).__name__}: {err}")
        if not result.changed or compaction is None:
            # Settle the request for its sender: no new state will come for it.
            self.publish(
                self._unchanged_topic,
                DeformUnchanged(req.stamp_s, self.form_id, req.seq, self.version),
            )
            return self.snapshot()
        self.compaction_s += seconds
        if sum(compaction.removed):
            self.removed_knots += sum(compaction.removed)
            self.compaction_deviation_m = max(self.compaction_deviation_m, compaction.deviation_m)
        reuse_samples(compaction.form, before, result.region)
        self.history.push(compaction.form)
        return self._changed(tuple(result.region))

    async def _step(
        self, tool: Any, spec: ToolSpec, form: Any, locus: Locus
    ) -> tuple[Any, Any, float]:
        """The deforming step, in the worker process when offloading (see :func:`deform_step`)."""
        if self._worker is not None:
            try:
                return await self._worker.run(spec, form, locus, self.compaction_tol_m)  # type: ignore[no-any-return]
            except BrokenProcessPool as err:
                logger.error(
                    "form %s: deform worker died (%s); deforming in process", self.form_id, err
                )
                self._worker = None
        return deform_step(tool, form, locus, self.compaction_tol_m)

    def _save(self, path: str) -> str:
        payload = {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "form_id": self.form_id,
            "state_version": self.version,
            "region": [list(r) for r in self.region],
            "form": self.form.to_dict(),
        }
        return str(write_json_atomically(path, payload))

    def _restore(self, path: str) -> FormState:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as err:
            raise FormatError(f"{path}: cannot read form actor state: {err}") from err
        if not isinstance(data, dict) or data.get("format") != STATE_FORMAT:
            raise FormatError(f"{path}: not a {STATE_FORMAT} file")
        if data.get("version") != STATE_VERSION:
            raise FormatError(
                f"{path}: state version {data.get('version')!r}; this ViSurf reads {STATE_VERSION}"
            )
        form = form_from_dict(data.get("form"))
        self.history.push(form)
        return self._changed(())

    async def _warm_up(self, tools: tuple[Any, ...]) -> int:
        """Run each tool's whole deforming step once where this node deforms (see
        :class:`~visurf.nodes.WarmUp`); the form is not changed."""
        specs = tuple(self.registry.spec(t) for t in tools)
        if self._worker is not None:
            return await self._worker.warm(specs, self.form, self.compaction_tol_m)
        return warm_step(self.registry, specs, self.form, self.compaction_tol_m)

    async def receive(self, message: Any) -> Any:
        """Apply one request (see the class docstring for the replies)."""
        if isinstance(message, DeformRequest):
            return await self._deform(message)
        if isinstance(message, UndoRequest | RedoRequest):
            if isinstance(message, UndoRequest):
                if not self.history.can_undo:
                    return self.snapshot()  # nothing to undo: no change, no new version
                self.history.undo()
            else:
                if not self.history.can_redo:
                    return self.snapshot()
                self.history.redo()
            return self._changed(())
        if isinstance(message, WarmUp):
            return await self._warm_up(message.tools)
        if isinstance(message, SaveFormRequest):
            return self._save(message.path)
        if isinstance(message, RestoreFormRequest):
            return self._restore(message.path)
        raise TypeError(f"form actor {self.name!r} does not handle {type(message).__name__}")
