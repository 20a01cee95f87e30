"""Running a sweep's cases: a local process pool or a Dask distributed cluster.

:func:`run_sweep` registers the cases in the store, skips the keys already done, and feeds
the rest to an executor through a bounded window (so the store's ``running`` rows are the
cases really in flight).  The sweep process is the store's only writer: every result is
committed as it arrives.

* Failures: a case whose function raises (or whose worker dies) is retried once; the
  second failure is recorded as ``failed`` with its message, and the sweep goes on.  A
  deterministic solver stop (:class:`shellgrip.sweep.cases.CaseStopped`, result
  ``retry: False``) is recorded at once: a rerun would stop at the same place.
* Ctrl-C (SIGINT) or SIGTERM: the queued cases are cancelled, the in-flight ones are
  stopped (local worker processes are terminated; Dask futures are cancelled), their rows
  go back to ``pending``, and the report says ``interrupted``.  Finished results stay.
* SIGKILL: nothing can run; the in-flight rows stay ``running`` until the next sweep on
  the store resets them to ``pending`` and computes them (at most the in-flight cases are
  lost, none is recomputed once committed).

Backends: :class:`LocalBackend` (``concurrent.futures.ProcessPoolExecutor`` with the
``forkserver`` start method, or ``spawn`` where there is none -- never a plain fork of the
sweep process, whose JAX may be running threads; workers ignore SIGINT so that the sweep
process alone decides how to stop) and :class:`DaskBackend`
(``dask.distributed``, imported only when used; ``pip install 'shellgrip[cluster]'``).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field

from shellgrip.sweep.cases import run_case
from shellgrip.sweep.definition import SweepDefinition
from shellgrip.sweep.store import SweepStore

#: attempts per case: the first run and one retry
MAX_ATTEMPTS = 2


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _mp_context():
    """forkserver where the platform has it, else spawn.

    The forkserver is a fresh process that imports shellgrip once (importing JAX creates no
    threads; its backend starts in each worker after the fork), so starting or restarting
    workers costs a fork instead of a full interpreter and JAX import each.
    """
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["shellgrip.sweep.cases"])
        return ctx
    return mp.get_context("spawn")


class LocalBackend:
    """Process pool on this machine (``workers`` processes, default the core count)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        n = workers if workers is not None else (os.cpu_count() or 1)
        if not (isinstance(n, int) and n >= 1):
            raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
        self.workers = n
        self._start()

    def _start(self) -> None:
        self.pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=_mp_context(),
                                           initializer=_ignore_sigint)

    @property
    def capacity(self) -> int:
        return self.workers

    def submit(self, payload: dict):
        return self.pool.submit(run_case, payload)

    def wait(self, futures, timeout: float):
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return done

    def restart(self) -> None:
        """A worker died (the pool is broken): start a fresh pool."""
        self.pool.shutdown(wait=False, cancel_futures=True)
        self._start()

    def cancel(self, futures) -> None:
        # concurrent.futures cannot cancel a running call; terminating the workers is the
        # only way to stop in-flight cases now (the private dict is the pool's process list)
        for f in futures:
            f.cancel()
        procs = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)

    def close(self) -> None:
        self.pool.shutdown(wait=True)


class DaskBackend:
    """Dask distributed: a scheduler address (``tcp://HOST:8786``) or a ready ``Client``."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, client=None):
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError("--scheduler needs Dask distributed, which is not installed: "
                             "pip install 'shellgrip[cluster]'") from None
        self._own = client is None
        if client is None:
            if not scheduler:
                raise ValueError("DaskBackend needs a scheduler address or a Client")
            try:
                client = Client(scheduler, timeout=30)
            except OSError as exc:
                raise ValueError(f"cannot reach the Dask scheduler at {scheduler}: {exc}; "
                                 f"is `dask scheduler` running there?") from None
        self.client = client

    @property
    def capacity(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    @property
    def workers(self) -> int:
        return len(self.client.nthreads())

    def submit(self, payload: dict):
        # a unique key per attempt: Dask must not hand back a cached earlier attempt
        return self.client.submit(run_case, payload, pure=False,
                                  key=f"shellgrip-case-{payload['key'][:16]}-{uuid.uuid4().hex}")

    def wait(self, futures, timeout: float):
        from dask.distributed import wait

        try:
            done, _ = wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return set()
        return done

    def restart(self) -> None:  # Dask replaces lost workers itself
        pass

    def cancel(self, futures) -> None:
        self.client.cancel(list(futures))

    def close(self) -> None:
        if self._own:
            self.client.close()


@dataclass(frozen=True)
class SweepReport:
    """What a :func:`run_sweep` call did.

    Attributes:
        store: path of the store.
        total: cases in the definition; skipped: already in the store (done, or failed
        without ``retry_failed``); computed / failed / unavailable: finished this run.
        interrupted: stopped by Ctrl-C / SIGTERM before the end.
        wall_s: wall time of this run (s); executor, workers: how it ran.
        counts, timings: the store's totals after the run (:meth:`SweepStore.counts`,
        :meth:`SweepStore.timings`).
    """

    store: str
    total: int
    skipped: int
    computed: int
    failed: int
    unavailable: int
    retried: int
    interrupted: bool
    wall_s: float
    executor: str
    workers: int
    counts: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


class _Progress:
    """A rich progress bar with ETA on a TTY, else a log line every 10 % (or none)."""

    def __init__(self, total: int, show: bool | None, log):
        self.total, self.log, self.n = total, log, 0
        self.bar = None
        tty = sys.stderr.isatty()
        if show is None:
            show = tty
        if show and tty and total:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                TextColumn("{task.fields[last]}"),
                                console=Console(stderr=True), transient=False)
            self.task = self.bar.add_task("sweep", total=total, last="")
            self.bar.start()
        self._next_log = 0.1

    def advance(self, result: dict) -> None:
        self.n += 1
        m = result.get("metrics") or {}
        last = f"{result['status']} {m.get('regime_name') or ''}".strip()
        if self.bar is not None:
            self.bar.update(self.task, advance=1, last=last)
        elif self.log and self.total and self.n / self.total >= self._next_log - 1e-9:
            self.log(f"[sweep] {self.n}/{self.total} cases ({100 * self.n / self.total:.0f} %)")
            self._next_log += 0.1

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _make_backend(workers, scheduler, client):
    if client is not None or scheduler:
        if workers is not None:
            raise ValueError("give either --workers (local processes) or --scheduler (Dask), "
                             "not both")
        return DaskBackend(scheduler, client)
    return LocalBackend(workers)


def run_sweep(
    definition: SweepDefinition,
    store_path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    retry_failed: bool = False,
    progress: bool | None = None,
    log=None,
    record_definition: bool = True,
) -> SweepReport:
    """Compute the cases of ``definition`` missing from the store at ``store_path``.

    Args:
        definition: the cases (:func:`shellgrip.sweep.definition.grid_sweep` or
            :func:`~shellgrip.sweep.definition.list_sweep`).
        store_path: the SQLite store (created if missing).
        workers: local worker processes (default: the core count).
        scheduler: Dask scheduler address, e.g. ``tcp://HOST:8786`` (instead of workers).
        client: a ready ``dask.distributed.Client`` (tests, notebooks).
        retry_failed: recompute cases recorded as failed by an earlier run.
        progress: progress bar (None: when stderr is a TTY).
        log: callable for log lines (None: silent).
        record_definition: store the definition as the one ``--resume`` continues.

    Returns:
        :class:`SweepReport`.
    """
    t0 = time.perf_counter()
    store = SweepStore(store_path)
    try:
        store.acquire()
        store.add_cases(definition.cases)
        if record_definition:
            store.set_meta("definition", definition.to_dict())
        status = store.status_of(c.key for c in definition.cases)
        skip = {"done"} | (set() if retry_failed else {"failed"})
        todo, seen = [], set()
        for c in definition.cases:
            if status.get(c.key) not in skip and c.key not in seen:
                todo.append(c)
                seen.add(c.key)
        skipped = len(definition.cases) - len(todo)
        if log:
            log(f"[sweep] {len(definition.cases)} cases, {skipped} already in {store.path}, "
                f"{len(todo)} to compute")
        if not todo:
            return _report(store, definition, skipped, {}, False, t0, "none", 0)
        backend = _make_backend(workers, scheduler, client)
        name, nworkers = backend.name, backend.workers  # before close: a closed Client
        try:                                             # cannot count its workers
            tally, interrupted = _drive(backend, store, todo, progress, log)
        finally:
            backend.close()
        return _report(store, definition, skipped, tally, interrupted, t0, name, nworkers)
    finally:
        store.close()


def _report(store, definition, skipped, tally, interrupted, t0, executor, workers):
    return SweepReport(
        store=str(store.path), total=len(definition.cases), skipped=skipped,
        computed=tally.get("done", 0), failed=tally.get("failed", 0),
        unavailable=tally.get("unavailable", 0), retried=tally.get("retried", 0),
        interrupted=interrupted, wall_s=time.perf_counter() - t0, executor=executor,
        workers=workers, counts=store.counts(), timings=store.timings())


def _drive(backend, store: SweepStore, todo, progress, log):
    """Feed cases through a window of 2 x capacity; returns (tally, interrupted)."""
    tally = {"done": 0, "failed": 0, "unavailable": 0, "retried": 0}
    queue = [(c.payload(), 1) for c in reversed(todo)]  # pop() from the end = run order
    inflight: dict = {}  # future -> (payload, attempt)
    bar = _Progress(len(todo), progress, log)
    old_term = None
    if threading.current_thread() is threading.main_thread():
        def _term(signum, frame):
            raise KeyboardInterrupt
        old_term = signal.signal(signal.SIGTERM, _term)
    interrupted = False
    # cases that were in flight when a pool broke: which one crashed it cannot be known, so
    # they are rerun one at a time, and only a crash while alone counts as an attempt
    isolate = 0
    try:
        while queue or inflight:
            window = 1 if isolate > 0 else 2 * backend.capacity
            while queue and len(inflight) < window:
                payload, attempt = queue.pop()
                try:
                    fut = backend.submit(payload)
                except cf.process.BrokenProcessPool:  # broke since the last wait
                    queue.append((payload, attempt))
                    break
                store.mark_running(payload["key"], attempt)
                inflight[fut] = (payload, attempt)
            if not inflight:  # the pool broke with nothing in flight
                backend.restart()
                continue
            n_inflight = len(inflight)
            done = backend.wait(list(inflight), timeout=0.5)
            broken = False
            for fut in done:
                payload, attempt = inflight.pop(fut)
                if isolate > 0 and n_inflight == 1:
                    isolate -= 1
                try:
                    result = fut.result()
                except Exception as exc:
                    lost = isinstance(exc, cf.process.BrokenProcessPool)
                    broken = broken or lost
                    if lost and n_inflight > 1:  # ambiguous: rerun alone, no attempt spent
                        queue.append((payload, attempt))
                        isolate += 1
                        continue
                    result = {"key": payload["key"], "status": "failed",
                              "error": f"worker lost: {type(exc).__name__}: {exc}"}
                if (result["status"] == "failed" and attempt < MAX_ATTEMPTS
                        and result.get("retry", True)):
                    tally["retried"] += 1
                    if log:
                        log(f"[sweep] case {payload['key'][:12]} (hbar={payload['design']['hbar']}"
                            f", tbar={payload['design']['tbar']}) failed, retrying: "
                            f"{result.get('error')}")
                    queue.append((payload, attempt + 1))
                    continue
                store.record_result(payload["key"], result, attempt)
                tally[result["status"]] = tally.get(result["status"], 0) + 1
                bar.advance(result)
            if broken:
                # every other in-flight future of a broken pool fails too: requeue them
                for fut, (payload, attempt) in list(inflight.items()):
                    queue.append((payload, attempt))
                    inflight.pop(fut)
                    isolate += 1
                backend.restart()
    except KeyboardInterrupt:
        interrupted = True
        if log:
            log(f"[sweep] interrupted: stopping {len(inflight)} case(s) in flight, "
                f"{len(queue)} not started; finished results are kept")
        backend.cancel(list(inflight))
        store.mark_pending(p["key"] for p, _ in inflight.values())
    finally:
        bar.close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    return tally, interrupted
