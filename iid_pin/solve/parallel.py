"""Dask for evaluations in parallel (the outer loop's starting vertices; the sweeps): a LocalCluster client or
one on an existing scheduler, a worker plugin that makes our own workers leave Ctrl-C to the driver, and one
that builds the inner problem once per worker process.

Compiled CasADi Functions and IPOPT instances do not travel between processes, so nothing built does:
each worker receives the problem spec (plain data) and the starting guess, builds its own solver once in
the plugin's setup (the compiled C code comes from the on-disk cache the main process filled), and every
task sends only design values and a warm-start vector and returns an Evaluation."""

import contextlib
import logging

import dask
import signal
import threading
import uuid

from distributed import Client, LocalCluster, WorkerPlugin, get_worker, wait

from iid_pin.base.errors import UserError
from iid_pin.solve.inner import Evaluation, build_inner, evaluate

POLL = 0.2   # s between checks of the stop request while waiting for workers
# A task whose worker dies is run again this many times, then it fails with KilledWorker. Dask's default (3)
# costs four worker restarts (and four times the memory) on a case that crashes or outgrows its memory limit
# every time; one retry still covers a worker lost to something else (the machine, another process).
WORKER_RETRIES = 1


@contextlib.contextmanager
def local_client(workers: int, processes: bool = True, memory_limit: float | None = None):
    """A Dask client on a LocalCluster on 127.0.0.1 of ``workers`` single-threaded worker processes
    (``processes=False``: worker threads in this process, in-process transport), closed on exit. ``memory_limit``: bytes per worker
    process (None: Dask's share of the machine), past 95 % of which its nanny restarts it."""
    with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_RETRIES}), \
            LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes,
                         **({"host": "127.0.0.1"} if processes else {}), dashboard_address=":0",
                         silence_logs=logging.ERROR,
                         memory_limit="auto" if memory_limit is None else int(memory_limit)) as cluster, \
            Client(cluster) as client:
        yield client


@contextlib.contextmanager
def remote_client(address: str, timeout: float):
    """A Dask client on the scheduler at ``address`` (e.g. tcp://host:8786) with at least one worker, or a
    UserError when it cannot be reached, or has no worker, within ``timeout`` seconds."""
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"cannot reach a Dask scheduler at {address!r} within {timeout:g} s ({reason}); start one "
                        "(dask scheduler) or leave --scheduler out for a LocalCluster", key="--scheduler") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            raise UserError(f"the Dask scheduler at {address!r} has no workers (waited {timeout:g} s); start some "
                            f"(dask worker {address})", key="--scheduler") from None
        yield client


def ignore_interrupt() -> None:
    """In a worker process: ignore SIGINT. A terminal's Ctrl-C reaches the workers of a LocalCluster too; it
    is the driver's to handle (it stops the run, keeps what it has and closes the cluster)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


class IgnoreInterrupt(WorkerPlugin):
    """Registered on the workers of our own LocalCluster (never on someone else's): they ignore Ctrl-C."""

    def setup(self, worker):
        ignore_interrupt()


class InnerOnWorker(WorkerPlugin):
    """Builds the inner problem when it is registered on a worker, once per worker process."""

    def __init__(self, spec, guess, name: str):
        self.spec, self.guess, self.name = spec, guess, name
        self.inner = None

    def setup(self, worker):
        ignore_interrupt()
        self.inner = build_inner(self.spec, self.guess)


def evaluate_on_worker(plugin: str, names, design, warm, criterion, term) -> Evaluation:
    """A task: one evaluation with the worker's own inner problem."""
    return evaluate(get_worker().plugins[plugin].inner, names, design, warm, criterion, term)


class WorkerPool:
    """Inner problems on the workers of a Dask client, evaluated in parallel."""

    def __init__(self, client: Client, spec, guess):
        self.client = client
        self.name = f"iid_pin-inner-{uuid.uuid4().hex[:12]}"
        client.register_plugin(InnerOnWorker(spec, guess, self.name), name=self.name)

    def map(self, tasks: list, stop=None) -> list:
        """Evaluations of ``tasks`` (tuples of evaluate's arguments after the problem), in order; on a stop
        request the unfinished ones are cancelled and come back as failed."""
        futures = [self.client.submit(evaluate_on_worker, self.name, *task, pure=False) for task in tasks]
        while True:
            try:
                wait(futures, timeout=POLL)
                break
            except TimeoutError:
                if stop is not None and stop.is_set():
                    break
        finished = [f.done() for f in futures]
        if not all(finished):
            self.client.cancel([f for f, ok in zip(futures, finished) if not ok])
        return [f.result() if ok else Evaluation(None, "Interrupted_By_User", 0, float("nan"))
                for f, ok in zip(futures, finished)]

    def close(self):
        with contextlib.suppress(Exception):
            self.client.unregister_worker_plugin(self.name)
