"""The driver's side of a sweep's faults (``sweep/run.py`` uses them): the clock of each case's time limit
(from the workers' start events), the hard cut (restart a worker through its nanny, after moving our other
cases off it), the worker threads there are, and the statuses of a case timed out or whose worker died."""

import contextlib
import time
import uuid

from distributed import KilledWorker, get_worker

START_TOPIC = "iid_pin-case-start"     # a worker's event when it starts a case: the driver's clock of its limit
RESTART_TIMEOUT = 60.0   # s to restart the worker of a case cut off


def announce_start(topic: str) -> None:
    try:
        worker = get_worker()
    except ValueError:            # not on a Dask worker: no clock to start
        return
    worker.log_event(topic, {"key": worker.get_current_task(), "worker": worker.address})


def timed_out_status(limit: float) -> str:
    return f"timed out after {limit:g} s"


def worker_died_status(exc: KilledWorker) -> str:
    return (f"worker died ({exc.allowed_failures + 1} times while solving it: a crash, or the worker's memory "
            "limit)")


def hard_cut_after(limit: float) -> float:
    """Seconds after its start at which a case still running is cut off: the limit, then a grace period for
    IPOPT's current iteration and the writing of the last iterate (the soft cut)."""
    return limit + 2.0 + 0.1 * limit


def has_nanny(client, worker: str) -> bool:
    """Whether ``worker`` can be restarted (Dask would shut one without a nanny down for good)."""
    try:
        return bool(client.scheduler_info(n_workers=-1)["workers"].get(worker, {}).get("nanny"))
    except Exception:             # noqa: BLE001 - not known: leave it alone
        return False


def restart_worker(client, worker: str) -> None:
    """Restart the worker (its nanny starts a fresh process): the only way to end a case hung in C code."""
    with contextlib.suppress(Exception):        # not waiting for the new process: the sweep goes on meanwhile
        client.sync(client.scheduler.restart_workers, workers=[worker], timeout=RESTART_TIMEOUT,
                    wait_for_workers=False, on_error="return", stimulus_id=f"iid_pin-cut-{uuid.uuid4().hex[:8]}")


def queued_on(client, worker: str, active: dict) -> list:
    """Our other cases Dask has put on ``worker`` (behind the one running there)."""
    try:
        keys = set(client.processing().get(worker, ()))
    except Exception:             # noqa: BLE001 - none known
        return []
    return [f for f in active if f.key in keys]


class CaseStarts:
    """When (driver clock) and where each case started, from the workers' events."""

    def __init__(self, client):
        self.client, self.topic = client, f"{START_TOPIC}-{uuid.uuid4().hex[:8]}"
        self.seen = {}
        try:
            client.subscribe_topic(self.topic, self._on_start)
        except Exception:         # noqa: BLE001 - no hard cut then; the soft one still holds
            self.topic = None

    def _on_start(self, event):
        _, msg = event
        self.seen[msg["key"]] = (time.monotonic(), msg["worker"])

    def overdue(self, key, after: float, workers) -> str | None:
        """The worker of case ``key`` if it has been running there longer than ``after`` seconds, else None.
        A case whose worker is gone (not in ``workers``) waits for its retry, whose start restarts its clock."""
        started = self.seen.get(key)
        if started is None or started[1] not in workers:
            return None
        return started[1] if time.monotonic() - started[0] > after else None

    def close(self):
        if self.topic is not None:
            with contextlib.suppress(Exception):
                self.client.unsubscribe_topic(self.topic)


def worker_threads(client, last: dict) -> dict:
    """{worker address: threads} now (``last`` when the scheduler does not answer)."""
    try:
        return dict(client.nthreads())
    except Exception:             # noqa: BLE001 - keep the last count
        return last
