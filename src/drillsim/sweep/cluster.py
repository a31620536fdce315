"""The Dask client a sweep runs on: an existing scheduler, or a LocalCluster of one-thread
worker processes started and closed here."""

from __future__ import annotations

import os

from drillsim.sweep.spec import SweepError, one_line


class Cluster:
    """A Dask client: on an existing scheduler, or on a LocalCluster started (and closed) here."""

    def __init__(self, scheduler=None, workers=None):
        import logging

        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="10s", set_as_default=False)
            except (OSError, ValueError, TypeError) as err:
                raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {one_line(err)}") from None
            try:
                self.client.wait_for_workers(1, timeout=30)
            except (TimeoutError, OSError):
                self.client.close()
                raise SweepError(f"the Dask scheduler at {scheduler} has no workers") from None
        else:
            n = workers
            if not n:
                n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster, set_as_default=False)

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
