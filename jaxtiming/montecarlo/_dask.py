"""Dask executor of :func:`jaxtiming.montecarlo._array.sweep_array` (optional extra ``jaxtiming[dask]``).

``dask="local:N"`` starts a ``LocalCluster`` of N single-threaded worker processes on the
loopback interface for the run (and stops it afterwards); any other string is the address of an
existing scheduler; a ``distributed.Client`` is used as it is.  The array kernel (numpy arrays)
is scattered to every worker once; each task (spectrum, amplitude range, realisation range)
draws its own random numbers from the run's seed (see :mod:`jaxtiming.montecarlo._array`), so a task is
the same computation wherever and whenever it runs.  Results come back to this process, the one
writer: each part is merged (and checkpointed in the caller's store) as it completes.  A worker
that dies loses only the tasks it held: the scheduler reschedules them on the restarted or the
other workers (``distributed.scheduler.allowed-failures``), and a task that raises is retried
``retries`` times.

Memory allocator.  Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``; setting it
switches off glibc's dynamic mmap threshold, so every XLA buffer above 128 kB is mmap'ed and
unmapped afresh and the kernel runs ~6x slower (measured on the same tasks).  The local cluster
is started without that variable (Dask's own configuration, no libc calls); for an external
cluster, start its workers without ``MALLOC_TRIM_THRESHOLD_`` (Dask's
``distributed.nanny.pre-spawn-environ`` setting) for the same speed.
"""

from __future__ import annotations

import hashlib
import os
import time

import numpy as np

import jaxtiming
from jaxtiming.caches import BoundedCache
from jaxtiming.errors import JaxtimingError

__all__ = ["run_dask", "parse_dask", "RETRIES"]

#: retries of a task that raises (a killed worker is handled by the scheduler, not by these)
RETRIES = 3

_CACHE = BoundedCache("montecarlo.dask_worker_runner", max_items=1)


def parse_dask(spec: str):
    """``"local:N"`` → ("local", N); anything else → ("address", spec).  One-line errors."""
    spec = str(spec).strip()
    if spec.startswith("local:"):
        try:
            n = int(spec[6:])
        except ValueError:
            n = 0
        if n < 1:
            raise JaxtimingError(f"--dask {spec!r}: use local:N with N >= 1 worker processes, or a scheduler address")
        return "local", n
    if not spec:
        raise JaxtimingError("--dask: empty scheduler address")
    return "address", spec


def _client(dask):
    try:
        # lazy: dask.distributed is an optional extra (0.35 s to import), needed by --dask only
        from distributed import Client, LocalCluster
    except ImportError:
        raise JaxtimingError("--dask needs the optional extra: pip install 'jaxtiming[dask]' "
                             "(dask[distributed])") from None
    if isinstance(dask, Client):
        return dask, None, f"dask {dask.scheduler.address}", False
    kind, val = parse_dask(dask)
    if kind == "local":
        from dask import config as dask_config  # lazy: as distributed (optional, --dask only)

        with dask_config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            cluster = LocalCluster(n_workers=val, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None)
        return Client(cluster), cluster, f"dask local:{val}", True
    try:
        return Client(val, timeout="20s"), None, val, True
    except (OSError, TimeoutError) as e:
        raise JaxtimingError(f"--dask {val}: cannot reach the Dask scheduler ({e})") from None


def _task(payload, task, build_runner):
    """Run one task in a worker: ``build_runner(payload)`` makes the runner (hence the compiled
    program) once per run and worker; it is cached here."""
    key = payload["key"]
    if key not in _CACHE:
        _CACHE.put(key, build_runner(payload))
    runner = _CACHE[key]
    c0, t0 = runner.compile_s, time.perf_counter()
    task, part = runner.collect(runner.dispatch(tuple(task)))
    compile_s = runner.compile_s - c0
    meta = {"compile_s": compile_s, "run_s": time.perf_counter() - t0 - compile_s, "pid": os.getpid()}
    return task, {k: np.asarray(v) for k, v in part.items()}, meta


def run_dask(dask, kern, cfg, spectra, chunk, todo, finish, *, build_runner):
    """Run ``todo`` tasks on Dask, calling ``finish(task, part)`` in this process as each
    completes.  ``build_runner(payload)`` — a module-level function, pickled by reference — makes a
    worker's task runner from the scattered payload (``kernel`` as numpy arrays, ``cfg`` JSON,
    ``spectra``, ``chunk``).  Returns (executor string, timing dict)."""
    client, cluster, executor, own = _client(dask)
    try:
        from distributed import as_completed  # lazy: as distributed (optional, --dask only)

        arrays = kern.to_numpy()
        h = hashlib.sha256(cfg.to_json().encode() + repr(spectra).encode() + str(chunk).encode())
        for k in sorted(arrays):
            h.update(arrays[k].tobytes())
        key = h.hexdigest()[:16]
        payload = {"key": key, "kernel": arrays, "cfg": cfg.to_json(), "spectra": tuple(spectra), "chunk": chunk,
                   "version": jaxtiming.__version__}
        t0 = time.perf_counter()
        [pay] = client.scatter([payload], broadcast=True, hash=False)
        futs = [client.submit(_task, pay, t, build_runner, retries=RETRIES, pure=False,
                              key=f"jaxtiming-{key}-{'-'.join(map(str, t))}") for t in todo]
        compile_s, run_s, pids = 0.0, 0.0, set()
        for fut in as_completed(futs):
            task, part, meta = fut.result()
            compile_s += meta["compile_s"]
            run_s += meta["run_s"]
            pids.add(meta["pid"])
            finish(tuple(task), part)
            fut.release()
        n_workers = len(client.scheduler_info().get("workers", {}))
        return executor, {"compile_s": compile_s, "run_s": run_s, "wall_s": time.perf_counter() - t0,
                          "workers": n_workers, "worker_processes_used": len(pids)}
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
