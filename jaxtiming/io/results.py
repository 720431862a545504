"""Sweep results: NetCDF-4 (HDF5) files that ``xarray.open_dataset`` reads, and checkpoints.

A running sweep writes every completed task (amplitude index, realisation range) to a part file
in ``RESULT.parts/`` (written to a temporary name, then renamed, so a part is either whole or
absent even after SIGKILL; each part carries the SHA-256 of its arrays and the fingerprint of
the run's configuration, seed and inputs, and one that fails either check is discarded and
recomputed, see :mod:`jaxtiming.io.output`).  A sweep started again with the same configuration
loads the parts instead of recomputing them; when all are there the NetCDF file is written
(again via a temporary name, removed if the write fails: a full disk leaves the parts and no
results file) and the parts are removed.  Because every task's random numbers depend only on
(seed, amplitude index, block), the resumed file equals an uninterrupted run's.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import pathlib
import platform
import shutil

import astropy
import jax
import numpy as np

import jaxtiming
from jaxtiming.io.output import atomic_write

__all__ = ["write_netcdf_atomic", "write_results", "file_sha256", "versions", "VARIABLE_UNITS", "label_variables"]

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


def versions() -> dict:
    out = {"jaxtiming": jaxtiming.__version__, "jax": jax.__version__, "numpy": np.__version__,
           "astropy": astropy.__version__, "python": platform.python_version()}
    try:
        # lazy: xarray costs 0.4 s to import and only the NetCDF writers need it
        import xarray
        out["xarray"] = xarray.__version__
    except ImportError:
        pass
    return out


def label_variables(ds, *, offset: str) -> None:
    """Units of every variable of a sweep dataset (:data:`VARIABLE_UNITS`, the amplitude's) and the
    description of its ``offset``."""
    for k, u in VARIABLE_UNITS.items():
        if k in ds:
            ds[k].attrs["units"] = u
    ds["amplitude"].attrs["units"] = "1 (h_c at f = 1/yr)"
    ds["offset"].attrs["description"] = offset


def write_results(path, out: dict, *, config_json: str, seed: int, inputs: dict, executor: str,
                  pulsar: str, extra_attrs: dict | None = None, note="") -> None:
    """Write the arrays of :func:`jaxtiming.montecarlo._sweep.sweep` to a NetCDF-4 file (atomically).

    ``inputs`` maps input names to checksums (or descriptions for built-in data).
    """
    # lazy: xarray costs 0.4 s to import and only the NetCDF writers need it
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
    label_variables(ds, offset="fitted minus true parameter value")
    ds["formal_error_scaled"].attrs["description"] = "formal error times sqrt(reduced chi2) (Tempo2's report)"
    if "peak_gwb" in ds:
        ds["peak_gwb"].attrs["description"] = "largest |GWB residual| over the TOAs (nonlinear sweeps)"
    ds.attrs.update({
        "title": f"jaxtiming sweep: {pulsar}", "pulsar": pulsar, "config": config_json,
        "seed": int(seed), "versions": json.dumps(versions()), "inputs": json.dumps(inputs),
        "executor": executor, "timing": json.dumps(out.get("timing", {})),
        "conventions": "offset in par-file units; RAJ in hours, DECJ in degrees",
    })
    if extra_attrs:
        ds.attrs.update(extra_attrs)
    write_netcdf_atomic(ds, path, note=note)


def write_netcdf_atomic(ds, path, *, note="") -> None:
    """Write an xarray Dataset as NetCDF-4 (h5netcdf) through a temporary file renamed into
    place, so that a killed or failed run never leaves a half-written results file.

    The file is serialised in memory first (about the size of its arrays) and written with plain
    file I/O: HDF5 writing to a disk that fills under it fails in its clean-up and crashes the
    process (a segmentation fault, with h5py 3.16 / HDF5 on a full tmpfs), whereas Python's file
    I/O raises ``OSError(ENOSPC)``.  A full disk — found before writing when the free space is
    short, or by the write itself — is one :class:`~jaxtiming.io.output.DiskFullError` line,
    with ``note``; the temporary file is removed."""
    def write(tmp):
        buf = io.BytesIO()
        ds.to_netcdf(buf, engine="h5netcdf")
        data = buf.getbuffer()
        free = shutil.disk_usage(tmp.parent).free
        if free < data.nbytes:
            raise OSError(errno.ENOSPC, f"{data.nbytes} bytes to write, {free} free", str(tmp))
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    atomic_write(pathlib.Path(path), write, note=note)
