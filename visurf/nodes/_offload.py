"""A form node's deformations in a worker process, off the process that runs a device.

A device node's cycle thread runs Python in the same process as the actors,
so it needs the interpreter lock every cycle; a deformation computing on the
event loop (tens of milliseconds for a curving or twisting fit) makes it miss
cycles. :class:`DeformWorker` runs the form node's whole deforming step, the
tool's deforming function and the compaction after it, in a separate process
(one, started with ``spawn`` so no thread of this process is forked), while
the event loop only waits. The step is the same pure functions as in process
(:func:`deform_step`), so the result is the same bit for bit: forms pickle as
their exact arrays (``SplineForm.__reduce__``), tool specs as their values.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import time
from typing import Any

from visurf.errors import DeformationError
from visurf.forms import Compaction, form_json
from visurf.forms.lowlevel import warm_up
from visurf.nodes._warmup import warm_up_locus
from visurf.tools import DeformResult, Locus, ToolRegistry, ToolSpec, compact_deformed

logger = logging.getLogger(__name__)


def deform_step(
    tool: Any, form: Any, locus: Locus, tol_m: float
) -> tuple[DeformResult, Compaction | None, float]:
    """Deform ``form`` with ``tool`` at ``locus``; compact a changed form within ``tol_m``.

    Returns:
        The tool's result, the compaction (None when nothing changed) and the
        seconds the compaction took.

    Raises:
        Whatever the tool raises (``DeformationError`` for a refused request).
    """
    result = tool.deform(form, locus)
    if not result.changed:
        return result, None, 0.0
    started = time.perf_counter()
    compaction = compact_deformed(result.form, result.region, tol_m)
    return result, compaction, time.perf_counter() - started


def _job(
    registry: ToolRegistry, spec: ToolSpec, form: Any, locus: Locus, tol_m: float
) -> tuple[DeformResult, Compaction | None, float, str | None]:
    """The worker's side: build the tool from its spec, :func:`deform_step`, and the new
    form's JSON text (what a recording of its state writes: made here, off the device's process)."""
    result, compaction, seconds = deform_step(registry.make(spec), form, locus, tol_m)
    text = None if compaction is None else form_json(compaction.form)
    return result, compaction, seconds, text


#: Linux prctl(2): the signal a process gets when its parent dies.
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """The worker's initializer: end with the form node's process, whatever kills it
    (a SIGKILL leaves no chance to shut the pool down): no orphan outlives a launch.

    A Ctrl-C in the terminal reaches the whole process group; the node that owns
    the worker stops it, so the worker itself ignores SIGINT (else it would print
    a KeyboardInterrupt traceback of its own)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the pool's own checks remain
        return
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _warm_up() -> None:
    """Import and compile the forms' kernels as the process starts."""
    warm_up()


def warm_step(registry: ToolRegistry, specs: tuple[ToolSpec, ...], form: Any, tol_m: float) -> int:
    """Run :func:`deform_step` (and the state's JSON) once per tool on ``form``, results
    discarded, so that every kernel a deformation needs is compiled where it runs.

    Returns:
        The number of tools run.
    """
    locus = warm_up_locus(form)
    if locus is None:
        return 0
    for spec in specs:
        with contextlib.suppress(DeformationError):
            _, compaction, _ = deform_step(registry.make(spec), form, locus, tol_m)
            if compaction is not None:
                form_json(compaction.form)
    return len(specs)


class DeformWorker:
    """One worker process that runs deforming steps for a form node.

    Args:
        registry: the tool registry (sent to the worker with each job without
            the tools it built; it must pickle: factories by import path or
            importable classes).
    """

    def __init__(self, registry: ToolRegistry) -> None:
        self._registry = registry
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_die_with_parent,
            initargs=(os.getpid(),),
        )
        self._pool.submit(_warm_up)  # start the process now: the first request need not

    async def run(
        self, spec: ToolSpec, form: Any, locus: Locus, tol_m: float
    ) -> tuple[DeformResult, Compaction | None, float]:
        """Run one step in the worker and wait for it without blocking the event loop.

        The new form comes back with its JSON text (:func:`visurf.forms.form_json`).

        Raises:
            Whatever the step raised in the worker, and
            ``concurrent.futures.process.BrokenProcessPool`` if the worker died.
        """
        loop = asyncio.get_running_loop()
        result, compaction, seconds, text = await loop.run_in_executor(
            self._pool, _job, self._registry, spec, form, locus, tol_m
        )
        if compaction is not None and text is not None:
            form_json(compaction.form, text)
        return result, compaction, seconds

    async def warm(self, specs: tuple[ToolSpec, ...], form: Any, tol_m: float) -> int:
        """:func:`warm_step` in the worker (reply: tools run)."""
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(  # type: ignore[no-any-return]
            self._pool, warm_step, self._registry, specs, form, tol_m
        )

    def close(self) -> None:
        """Stop the worker (a step still running is abandoned)."""
        self._pool.shutdown(wait=False, cancel_futures=True)
