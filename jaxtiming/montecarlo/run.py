"""A checkpointed sweep written to a results file: one pulsar or an array, resumable.

:func:`run_sweep` runs :func:`~jaxtiming.montecarlo.sweep` (one pulsar) or
:func:`~jaxtiming.montecarlo.sweep_array` (several) with its tasks checkpointed in
``OUTPUT.parts/`` (a fingerprint of the configuration and the inputs: a killed run started again
with the same configuration and inputs resumes from its completed tasks), writes the NetCDF-4
results and removes the parts.  :func:`sweep_output` checks and locks the output before any work;
:func:`sweep_noise_model` is the GLS sweep's noise model, read strictly.

Host side: no JAX transforms apply.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import time

from jaxtiming.errors import NoiseError
from jaxtiming.io.array_spec import write_array_results
from jaxtiming.io.output import check_output_dir, check_output_file, on_disk_full, output_lock
from jaxtiming.io.results import file_sha256, write_results
from jaxtiming.montecarlo._array import ArrayPartStore, sweep_array
from jaxtiming.montecarlo._checkpoint import PartStore
from jaxtiming.montecarlo._sweep import default_workers, sweep
from jaxtiming.noise import DEFAULT_NMODES, NoiseModel, noise_model_for, resolve_noise

__all__ = ["run_sweep", "sweep_output", "sweep_noise_model"]


@contextlib.contextmanager
def sweep_output(output, *, option: str = "-o"):
    """Check ``output`` (a file in a writable directory) and its checkpoint directory, then hold
    its lock for the block; a full disk inside the block is one line naming the parts kept."""
    check_output_file(output, (), option=option)
    check_output_dir(str(output) + ".parts")
    with output_lock(output), on_disk_full(output):
        yield


def sweep_noise_model(psr, source, *, nmodes: int = DEFAULT_NMODES, inputs: dict | None = None,
                      option: str = "--noise") -> NoiseModel:
    """The GLS sweep's noise model of ``source`` (:func:`jaxtiming.noise.resolve_noise`), strict:
    a file of another pulsar, or a term selecting no TOA, is an error.  A file's name and
    checksum join ``inputs`` (``noise``, ``noise_sha256``)."""
    src = "par" if source is None else source
    spec = resolve_noise(src, psr, nmodes=nmodes, strict=True, option=option)
    if src not in ("par", "white") and inputs is not None:
        inputs["noise"], inputs["noise_sha256"] = str(src), file_sha256(src)
    try:
        return noise_model_for(psr, spec, strict=True)
    except NoiseError as exc:
        raise NoiseError(f"{option} {src}: {exc}") from None


def _parts_note(store):
    """What a full disk leaves of a checkpointed sweep, for its one-line error."""
    return lambda: (f"{store.n_parts} completed checkpoint part(s) kept in {store.dir}: free some "
                    f"space and run the same command again to resume from them")


def run_sweep(psr_or_pulsars, cfg, output, *, inputs: dict, chunk: int | None = None, workers: int | None = None,
              dask=None, progress=None, noise=None, nmodes: int = DEFAULT_NMODES,
              t_start: float | None = None) -> dict:
    """Run the sweep ``cfg`` (a resolved :class:`~jaxtiming.montecarlo.SweepConfig`) and write
    ``output`` (NetCDF-4); returns the sweep's dict with ``resumed`` and ``discarded`` (tasks
    taken from the checkpoint, damaged parts recomputed).

    ``psr_or_pulsars``: one :class:`~jaxtiming.pulsar.Pulsar`, or a list (the array sweep, one
    shared background: ``workers`` and ``noise`` do not apply; ``dask`` runs its tasks on Dask).
    ``inputs`` describes the inputs with their checksums (:func:`jaxtiming.simulate.load_target`);
    with the configuration it fingerprints the checkpoint.  ``noise`` (``cfg.fitter == "gls"``):
    a :class:`~jaxtiming.noise.NoiseModel`, else the source :func:`sweep_noise_model` reads
    (default ``cfg.noise``).  ``workers`` default :func:`default_workers`; ``t_start`` the
    process's start (:func:`time.perf_counter`) for the ``startup_s``/``command_s`` timings.
    """
    t0 = time.perf_counter()
    t_start = t0 if t_start is None else t_start
    if isinstance(psr_or_pulsars, (list, tuple)):
        return _run_array(list(psr_or_pulsars), cfg, output, inputs=inputs, chunk=chunk, dask=dask,
                          t0=t0, t_start=t_start)
    psr, gls = psr_or_pulsars, cfg.fitter == "gls"
    nm = None
    if gls:
        nm = noise if isinstance(noise, NoiseModel) else sweep_noise_model(
            psr, cfg.noise if noise is None else noise, nmodes=nmodes, inputs=inputs)
    fp = hashlib.sha256((cfg.to_json() + json.dumps(inputs, sort_keys=True)).encode()).hexdigest()
    store = PartStore(str(output) + ".parts", fp)
    out = sweep(psr, cfg, chunk=chunk, store=store, progress=progress,
                workers=default_workers() if workers is None else workers, noise=nm)
    tm = out["timing"]
    executor = "single" if tm["workers"] == 1 else f"processes:{tm['workers']}"
    tm["startup_s"] = t0 - t_start
    tm["command_s"] = time.perf_counter() - t_start
    out["resumed"], out["discarded"] = store.loaded, len(store.discarded)
    noise_attrs = ({"fitter": "gls", "noise": cfg.noise, "noise_components": ",".join(nm.components()),
                    "noise_draw": cfg.noise_draw} if gls else {"fitter": "wls"})
    write_results(output, out, config_json=cfg.to_json(), seed=cfg.seed, inputs=inputs,
                  executor=executor, pulsar=psr.name,
                  extra_attrs={"n_tasks": tm["tasks"], "resumed_tasks": out["resumed"],
                               "discarded_parts": out["discarded"], "ephemeris": psr.ephemeris_label,
                               **noise_attrs},
                  note=_parts_note(store))
    store.remove()
    return out


def _run_array(pulsars, cfg, output, *, inputs, chunk, dask, t0, t_start):
    fp = hashlib.sha256((cfg.to_json() + json.dumps(inputs, sort_keys=True) + "array").encode()).hexdigest()
    store = ArrayPartStore(str(output) + ".parts", fp)
    out = sweep_array(pulsars, cfg, chunk=chunk, store=store, dask=dask)
    tm = out["timing"]
    tm["startup_s"] = t0 - t_start
    tm["command_s"] = time.perf_counter() - t_start
    out["resumed"], out["discarded"] = store.loaded, len(store.discarded)
    write_array_results(output, out, config_json=cfg.to_json(), seed=cfg.seed, inputs=inputs,
                        extra_attrs={"resumed_tasks": out["resumed"], "discarded_parts": out["discarded"],
                                     "ephemeris": json.dumps({p.name: p.ephemeris_label for p in pulsars})},
                        note=_parts_note(store))
    store.remove()
    return out
