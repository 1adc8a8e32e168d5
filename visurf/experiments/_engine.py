"""The Dask engine: a loopback LocalCluster by default, or an existing scheduler by address.

By default :func:`open_client` starts a ``LocalCluster`` on 127.0.0.1 with no
dashboard, one single-threaded worker process per core (``workers``), so no
socket is opened beyond loopback. With ``scheduler="tcp://host:8786"`` it
connects to a running cluster instead: the scheduler and every worker need
ViSurf installed, the same version as here; :func:`check_versions` says which
worker runs what, and refuses a mismatch before anything is submitted.

Each worker is warmed once (:class:`WarmUpPlugin`, a Dask ``WorkerPlugin``):
every built-in tool collides and deforms a small patch, so numba compiles (or
loads from its on-disk cache) before the first variant's clock starts.
numba's cache must be writable: the workers of a LocalCluster get
``NUMBA_CACHE_DIR`` from :func:`numba_cache_dir` (the caller's if set; else
beside the sources when that folder is writable, as in a checkout; else
``$XDG_CACHE_HOME/visurf/numba``). Workers of an existing cluster keep theirs.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from distributed import Client, LocalCluster, WorkerPlugin

import visurf
from visurf.errors import ExperimentError

logger = logging.getLogger(__name__)

#: How long to wait for a scheduler to answer, and for its first worker, s.
CONNECT_TIMEOUT_S = 20.0
#: Depth of the warm-up presses, m.
WARM_UP_DEPTH_M = 0.002
#: Packages whose versions are reported at connect (ViSurf's must match).
CHECKED_PACKAGES = ("visurf", "numba", "numpy", "msgspec")


def warm_up_kernels() -> float:
    """Compile (or load) what a variant needs: a small process of every built-in tool, replayed
    and measured as a variant is (compaction, every built-in metric).

    Returns:
        The seconds it took.
    """
    started = time.perf_counter()
    from visurf.experiments._metrics import BUILTIN_METRICS
    from visurf.experiments._run import Job, ProcessPayload, run_variant
    from visurf.forms import default_tolerance_m, flat_patch
    from visurf.forms.lowlevel import warm_up
    from visurf.tools import DeformationProcess, Locus, ProcessStep, default_registry

    warm_up()
    patch = flat_patch(8, 8, (3, 3), (0.2, 0.2))
    press = tuple(Locus((0.0, 0.004 * k, -WARM_UP_DEPTH_M), time_s=0.1 * k) for k in range(2))
    for kind in default_registry(entry_points=False).kinds():
        # each tool on a fresh patch: one after the other they would grow a net for nothing
        step = ProcessStep({"kind": kind}, press)
        process = DeformationProcess(patch, (step,), default_tolerance_m(patch))
        payload = ProcessPayload(process, "warm-up", 1000.0, 2.0, BUILTIN_METRICS)
        result = run_variant(payload, Job(0, "", (), 0), patch)
        if result.status != "ok":
            logger.warning(
                "warm-up with %s failed (a first variant will compile): %s", kind, result.error
            )
    return time.perf_counter() - started


class WarmUpPlugin(WorkerPlugin):  # type: ignore[misc]
    """Warms a worker's numba kernels once, when it joins (see :func:`warm_up_kernels`)."""

    name = "visurf-warm-up"
    idempotent = True

    def setup(self, worker: Any) -> None:
        """Warm up; a failure here is the worker's (Dask logs it and the task shows it)."""
        seconds = warm_up_kernels()
        logger.info("worker %s warmed up in %.1f s", worker.address, seconds)


def numba_cache_dir() -> Path | None:
    """Where LocalCluster workers keep numba's cache; None: numba's own choice (beside the sources).

    Raises:
        ExperimentError: ``NUMBA_CACHE_DIR`` is set to a folder that cannot be written.
    """
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        folder = Path(given)
        with contextlib.suppress(OSError):
            folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise ExperimentError(
                f"NUMBA_CACHE_DIR={given} is not writable; point it at a folder you may write to"
            )
        return folder
    package = Path(visurf.__file__).resolve().parent
    if os.access(package, os.W_OK):
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "visurf" / "numba"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def check_versions(client: Any, where: str) -> dict[str, str]:
    """Refuse a cluster whose workers run another ViSurf (or none).

    Returns:
        worker address -> its ViSurf version.

    Raises:
        ExperimentError: naming each worker that differs, and what to install.
    """
    try:
        versions = client.get_versions(packages=list(CHECKED_PACKAGES))
    except Exception as err:  # distributed raises what the wire gives it
        raise ExperimentError(f"{where}: cannot ask the cluster for its versions: {err}") from err
    mine = visurf.__version__
    found: dict[str, str] = {}
    wrong = []
    for address, info in sorted(versions.get("workers", {}).items()):
        packages = info.get("packages", {}) if isinstance(info, dict) else {}
        theirs = packages.get("visurf")
        found[address] = str(theirs)
        if theirs != mine:
            wrong.append(
                f"{address} has {'no visurf' if theirs is None else 'visurf ' + str(theirs)}"
            )
        for name in ("numba", "numpy"):
            if packages.get(name) != versions["client"]["packages"].get(name):
                logger.warning(
                    "%s: worker %s has %s %s, here %s: results may differ in the last bits",
                    where,
                    address,
                    name,
                    packages.get(name),
                    versions["client"]["packages"].get(name),
                )
    if wrong:
        raise ExperimentError(
            f"{where}: the workers must run visurf {mine}, as here: {'; '.join(wrong)}. "
            f"Install visurf {mine} where the workers run (pip install visurf=={mine}) and "
            "restart them"
        )
    return found


@contextlib.contextmanager
def open_client(
    scheduler: str | None = None,
    workers: int | None = None,
    *,
    timeout_s: float = CONNECT_TIMEOUT_S,
) -> Iterator[Any]:
    """A Dask client: a new loopback LocalCluster, or the scheduler at ``scheduler``.

    Args:
        scheduler: ``tcp://host:port`` of a running scheduler, or None for a LocalCluster.
        workers: worker processes of the LocalCluster (default: one per core).
        timeout_s: how long to wait for the scheduler, and for its first worker, s.

    Yields:
        The ``distributed.Client``, its workers warmed up. Leaving closes the
        client (and the LocalCluster it started).

    Raises:
        ExperimentError: the scheduler cannot be reached, has no workers, or
            its workers run another ViSurf.
    """
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            env = {}
            cache = numba_cache_dir()
            if cache is not None:
                env["NUMBA_CACHE_DIR"] = str(cache)
            n = workers or os.cpu_count() or 1
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    # the scheduler serves its health routes over HTTP even with no
                    # dashboard, on 8787 unless told: a random loopback port instead
                    scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                    silence_logs=logging.ERROR,
                    env=env,
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(
                    Client(scheduler, timeout=f"{timeout_s}s", set_as_default=False)
                )
            except (OSError, TimeoutError) as err:
                raise ExperimentError(
                    f"cannot reach the Dask scheduler at {scheduler}: {err}; start one "
                    "(dask scheduler) or leave out --scheduler for a cluster on this machine"
                ) from err
            try:
                client.wait_for_workers(1, timeout=timeout_s)
            except TimeoutError as err:
                raise ExperimentError(
                    f"the scheduler at {scheduler} has no workers; start some "
                    f"(dask worker {scheduler})"
                ) from err
            check_versions(client, scheduler)
        client.register_plugin(WarmUpPlugin())
        yield client
