"""Fixtures shared by several test modules."""

import logging

import pytest


@pytest.fixture(scope="module")
def scheduler():
    """An existing Dask cluster (2 worker processes, one thread each): the --scheduler path of
    sweeps."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    yield cluster.scheduler_address
    cluster.close()
