"""Sweeps on a Dask cluster: the runs in chunks, each chunk stepped together in arrays on a
worker (scara_smc.sim.sweep.sweep), the results put back in run order.

``sweep --workers N`` starts a local cluster (N worker processes on 127.0.0.1);
``sweep --scheduler tcp://HOST:PORT`` uses a running one (``dask scheduler`` and
``dask worker``, or any Dask deployment whose workers have scara_smc installed). A chunk is
the same computation wherever it runs, so the results equal the in-process sweep's.
"""
from __future__ import annotations

import os
from typing import Any, Iterator

from scara_smc.sim.sweep import SweepResult, sweep

# runs per chunk: a chunk's time is mostly the per-sample Python of a step until it holds a
# few thousand runs (here: 100 runs 3 s, 400 runs 2.9 s, 2000 runs 6.5 s), so chunks must
# be large for a cluster to pay (bench/sweep_cluster.py)
DEFAULT_CHUNK_RUNS = 2000


def run_chunk(call: dict[str, Any]) -> SweepResult:
    """One chunk on a worker (a top-level function, so that Dask can send it)."""
    return sweep(**call)


def local_client(workers: int):
    """A Dask client of a new cluster of ``workers`` processes on loopback, one thread each;
    the compiled dynamics of each share this machine's CPUs out between them."""
    from dask.distributed import Client, LocalCluster
    cpus_each = max(1, (os.cpu_count() or 1) // workers)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=None,
                           env={'NUMBA_NUM_THREADS': str(cpus_each)})
    return Client(cluster)


def remote_client(address: str, timeout: float = 30.0):
    """A Dask client of the running scheduler at ``address`` (tcp://host:port)."""
    from dask.distributed import Client
    return Client(address, timeout=timeout)


def chunk_runner(client):
    """A sweep_runs() ``run_chunks`` that submits every chunk to ``client`` and yields each
    result as it arrives."""
    def run_chunks(calls: list[dict[str, Any]]) -> Iterator[tuple[int, SweepResult]]:
        from dask.distributed import as_completed
        values = client.scatter(calls[0]['values'], broadcast=True)  # sent once per worker
        futures = {client.submit(run_chunk, {**call, 'values': values}, pure=False): i
                   for i, call in enumerate(calls)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    return run_chunks
