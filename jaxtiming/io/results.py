"""Sweep results: NetCDF-4 (HDF5) files that ``xarray.open_dataset`` reads, and checkpoints.

A running sweep writes every completed task (amplitude index, realisation range) to a part file
in ``RESULT.parts/`` (written to a temporary name, then renamed, so a part is either whole or
absent even after SIGKILL).  A sweep started again with the same configuration loads the parts
instead of recomputing them; when all are there the NetCDF file is written (again via a
temporary name) and the parts are removed.  Because every task's random numbers depend only on
(seed, amplitude index, block), the resumed file equals an uninterrupted run's.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import platform
import shutil

import numpy as np

from jaxtiming.errors import JaxtimingError

__all__ = ["write_netcdf_atomic", "TaskLedger", "PartStore", "write_results", "file_sha256", "VARIABLE_UNITS"]

#: units of the result variables (offsets and errors are in each parameter's par-file unit)
VARIABLE_UNITS = {"offset": "par-file unit of the parameter (fitted minus true)",
                  "formal_error": "par-file unit of the parameter",
                  "formal_error_scaled": "par-file unit of the parameter",
                  "chi2": "1", "wrms": "us", "phase_ok": "1", "peak_gwb": "s"}


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class PartStore:
    """Checkpoint directory of one sweep: ``config.json`` and one ``.npz`` per completed task."""

    def __init__(self, directory, fingerprint: str):
        self.dir = pathlib.Path(directory)
        self.fingerprint = fingerprint
        cfg = self.dir / "config.json"
        if self.dir.exists() and cfg.exists():
            old = json.loads(cfg.read_text()).get("fingerprint")
            if old != fingerprint:
                raise JaxtimingError(f"{self.dir}: checkpoint of a different sweep (configuration or inputs "
                                     f"changed); remove the directory or choose another output")
        else:
            self.dir.mkdir(parents=True, exist_ok=True)
            tmp = cfg.with_suffix(".tmp")
            tmp.write_text(json.dumps({"fingerprint": fingerprint}))
            os.replace(tmp, cfg)

    def _path(self, task):
        ia, r0, r1 = task
        return self.dir / f"a{ia:05d}_r{r0:07d}_{r1:07d}.npz"

    def has(self, task) -> bool:
        return self._path(task).exists()

    def load(self, task) -> dict:
        with np.load(self._path(task)) as z:
            return {k: z[k] for k in z.files}

    def save(self, task, part: dict) -> None:
        path = self._path(task)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez(tmp, **part)
        os.replace(tmp, path)

    @property
    def n_parts(self) -> int:
        return len(list(self.dir.glob("a*_r*.npz")))

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


def _versions() -> dict:
    import astropy
    import jax

    import jaxtiming

    out = {"jaxtiming": jaxtiming.__version__, "jax": jax.__version__, "numpy": np.__version__,
           "astropy": astropy.__version__, "python": platform.python_version()}
    try:
        import xarray
        out["xarray"] = xarray.__version__
    except ImportError:
        pass
    return out


def write_results(path, out: dict, *, config_json: str, seed: int, inputs: dict, executor: str,
                  pulsar: str, extra_attrs: dict | None = None) -> None:
    """Write the arrays of :func:`jaxtiming.montecarlo._sweep.sweep` to a NetCDF-4 file (atomically).

    ``inputs`` maps input names to checksums (or descriptions for built-in data).
    """
    import xarray as xr

    params = list(out["parameters"])
    coords = {"amplitude": ("amplitude", np.asarray(out["amplitudes"])),
              "realisation": ("realisation", np.arange(out["chi2"].shape[1])),
              "parameter": ("parameter", np.array(params, dtype=object))}
    dims3 = ("amplitude", "realisation", "parameter")
    dims2 = ("amplitude", "realisation")
    data = {
        "offset": (dims3, out["offset"]),
        "formal_error": (dims3, out["formal_error"]),
        "formal_error_scaled": (dims3, out["formal_error_scaled"]),
        "chi2": (dims2, out["chi2"]),
        "wrms": (dims2, out["wrms_us"]),
        "phase_ok": (dims2, out["phase_ok"].astype(np.int8)),
    }
    if "peak_gwb_s" in out:         # nonlinear sweeps only
        data["peak_gwb"] = (dims2, out["peak_gwb_s"])
    ds = xr.Dataset(data, coords=coords)
    for k, u in VARIABLE_UNITS.items():
        if k in ds:
            ds[k].attrs["units"] = u
    ds["amplitude"].attrs["units"] = "1 (h_c at f = 1/yr)"
    ds["offset"].attrs["description"] = "fitted minus true parameter value"
    ds["formal_error_scaled"].attrs["description"] = "formal error times sqrt(reduced chi2) (Tempo2's report)"
    if "peak_gwb" in ds:
        ds["peak_gwb"].attrs["description"] = "largest |GWB residual| over the TOAs (nonlinear sweeps)"
    ds.attrs.update({
        "title": f"jaxtiming sweep: {pulsar}", "pulsar": pulsar, "config": config_json,
        "seed": int(seed), "versions": json.dumps(_versions()), "inputs": json.dumps(inputs),
        "executor": executor, "timing": json.dumps(out.get("timing", {})),
        "conventions": "offset in par-file units; RAJ in hours, DECJ in degrees",
    })
    if extra_attrs:
        ds.attrs.update(extra_attrs)
    write_netcdf_atomic(ds, path)


def write_netcdf_atomic(ds, path) -> None:
    """Write an xarray Dataset as NetCDF-4 (h5netcdf) through a temporary file renamed into
    place, so that a killed run never leaves a half-written results file."""
    path = pathlib.Path(path)
    tmp = path.with_name(path.name + ".tmp")
    ds.to_netcdf(tmp, engine="h5netcdf")
    os.replace(tmp, path)


class TaskLedger:
    """The tasks of a run and their checkpoints: tasks already in ``store`` (a PartStore) are
    loaded through ``put(task, part)`` at once, the rest are listed in ``todo``; ``finish``
    puts a computed part, saves it and reports ``progress(done, total)``.  ``setup_s`` and
    ``first_s`` (the first computed task, after the set-up) time the run from ``t0``."""

    def __init__(self, tasks, put, *, store=None, progress=None, t0=None):
        import time

        self._clock = time.perf_counter
        self.t0 = self._clock() if t0 is None else t0
        self.put, self.store, self.progress, self.total = put, store, progress, len(tasks)
        self.todo = []
        for t in tasks:
            if store is not None and store.has(t):
                put(t, store.load(t))
            else:
                self.todo.append(t)
        self.setup_s = self._clock() - self.t0
        self.done = self.total - len(self.todo)
        self.first_s = None

    def finish(self, task, part) -> None:
        self.put(task, part)
        if self.store is not None:
            self.store.save(task, part)
        self.done += 1
        if self.first_s is None:
            self.first_s = self._clock() - self.t0 - self.setup_s
        if self.progress is not None:
            self.progress(self.done, self.total)
