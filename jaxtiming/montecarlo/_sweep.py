"""The Monte-Carlo grid of Ellis, McLaughlin & Verbiest (2012), Sect. 2.4: for every amplitude
and realisation, a GW background is injected into one pulsar's residuals (with fresh white
noise) and the full timing model is refitted.  This is the one place that jits the batch.

Randomness: every block of :data:`RNG_BLOCK` realisations of amplitude index ``ia`` draws its
inputs from ``numpy.random.Generator(PCG64(SeedSequence(seed, spawn_key=(ia, block))))``
(``ia`` replaced by 0 with ``common_random``), so the results do not depend on the chunk size,
the order of the chunks, or an interruption (see :mod:`jaxtiming.io.results` for checkpoints).
Further streams of the same block are numbered by a third spawn-key entry:
``spawn_key=(ia, block, 1)``: the nonlinear paths' explicit white noise (numpy normals);
``spawn_key=(ia, block, 2)``: a GLS sweep's noise model draws (``noise_draw="toas"``): its
``generate_state(2)`` (uint32) is a JAX key, realisation j of the block (0 ≤ j < RNG_BLOCK) uses
``jax.random.fold_in(key, j)`` and :func:`jaxtiming.noise.draw_noise` folds in each component's
index (``inject_noise(key, model, RNG_BLOCK)`` gives the same block of draws).  A GLS sweep
draws stream 0 exactly as the WLS sweep does, so with equal seeds both inject the same backgrounds.
The draws are made on the host while the previous chunk runs (JAX dispatch is asynchronous).
"""

from __future__ import annotations

import atexit
import functools
import itertools
import json
import math
import multiprocessing as mp
import os
import queue
import threading
import time
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.caches import BoundedCache, fingerprint, register
from jaxtiming.constants import KPC_M
from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.spectra import BANDS, as_spectrum
from jaxtiming.montecarlo._checkpoint import TaskLedger
from jaxtiming.montecarlo._kernel import (
    N_UNIFORM,
    GLSKernel,
    PulsarKernel,
    build_fourier_kernel,
    build_gls_kernel,
    build_kernel,
    direct_batch,
    fast_batch,
    finish_amplitudes,
    fourier_direct_batch,
    fourier_fast_batch,
    gls_direct_batch,
    gls_fast_batch,
    pad_kernel,
)
from jaxtiming.montecarlo._nonlinear import NonlinearModel, nonlinear_batch
from jaxtiming.noise import noise_model_for, resolve_noise, stack_dm_rows

__all__ = ["SweepConfig", "sweep", "amplitude_grid", "draw_inputs", "draw_gaussian_inputs", "default_workers",
           "auto_chunk", "RNG_BLOCK", "INNER_BATCH", "noise_keys"]

#: realisations per random-number block (a constant of the algorithm: changing it changes draws)
RNG_BLOCK = 50
#: realisations evaluated together inside the jitted kernel
INNER_BATCH = 16


#: The amplitude grid of ``sweep`` and ``predict`` when none is given (:func:`amplitude_grid`'s
#: ``LO:HI:N``): 200 log-spaced amplitudes of h_c at 1/yr from 1e-15 to 1e-13.
DEFAULT_AMPLITUDES = "1e-15:1e-13:200"


def amplitude_grid(spec: str) -> tuple:
    """``"LO:HI:N"`` → N log-spaced amplitudes; ``"A1,A2,..."`` → those; a float → one."""
    spec = str(spec).strip()
    try:
        if ":" in spec:
            lo, hi, n = spec.split(":")
            lo, hi, n = float(lo), float(hi), int(n)
            if not (0 < lo <= hi) or n < 1:
                raise ValueError
            return tuple(float(x) for x in np.geomspace(lo, hi, n))
        vals = tuple(float(x) for x in spec.split(",") if x)
        if not vals or any(not v > 0 for v in vals):
            raise ValueError
        return vals
    except ValueError:
        raise JaxtimingError(f"bad amplitude grid {spec!r}: use LO:HI:N (log-spaced) or A1,A2,... (all > 0)") from None


@dataclass(frozen=True)
class SweepConfig:
    """Configuration of a sweep (frozen; recorded in the results file).

    Defaults are the paper's: 200 amplitudes log-spaced over 1e-15–1e-13, 1000 realisations of
    1000 plane-wave sources each, power law α = −2/3 over the "normal" band 1e-9–1e-7 Hz, pulsar
    term on, fresh white noise, independent realisations per amplitude, linearised fit.

    Validated when built (a bad value is a one-line :class:`~jaxtiming.errors.JaxtimingError`);
    :meth:`from_toml` reads a ``[sweep]`` table whose keys are these fields, e.g.::

        [sweep]
        amplitudes = "1e-15:1e-13:50"   # or a list of amplitudes
        realisations = 1000
        spectrum = "broken:svc08"
        band = [1e-9, 1e-7]
    """

    amplitudes: tuple = field(default_factory=lambda: amplitude_grid("1e-15:1e-13:200"))
    realisations: int = 1000
    sources: int = 1000
    spectrum: str = "powerlaw"
    band: tuple | None = None           # None: the spectrum's own band, else "normal" 1e-9–1e-7 Hz
    generator: str = "planewave"
    white: bool = True
    pulsar_term: bool = True
    common_random: bool = False
    fit: str = "linear"
    path: str = "fast"
    seed: int = 0
    distance_kpc: float | None = None
    n_freqs: int = 200                  # Fourier bins of the Gaussian generator
    phase_wrap: bool = False            # emulate phase wrapping + phase tracking (iterated path)
    n_iter: int = 3                     # Gauss-Newton iterations of fit = "iterated"
    fitter: str = "wls"                 # "wls" (white σ) or "gls" (the noise model's covariance)
    noise: str | None = None            # GLS: the noise model's source ("par", a file); the model is sweep(noise=...)
    noise_draw: str = "toas"            # GLS: "toas" (draw_noise at every TOA) or "parameter" (exact in distribution)

    def __post_init__(self):
        if isinstance(self.amplitudes, str):
            object.__setattr__(self, "amplitudes", amplitude_grid(self.amplitudes))
        object.__setattr__(self, "amplitudes", tuple(float(a) for a in self.amplitudes))
        if self.band is not None:
            object.__setattr__(self, "band", tuple(float(b) for b in self.band))
        self.validate()

    def validate(self) -> None:
        """Check every field (run when the configuration is built)."""
        if not self.amplitudes or not all(math.isfinite(a) and a > 0 for a in self.amplitudes):
            raise JaxtimingError(f"amplitudes must be finite and > 0, got {self.amplitudes[:4]}")
        for name in ("realisations", "sources", "n_freqs", "n_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise JaxtimingError(f"{name} must be a whole number >= 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise JaxtimingError(f"seed must be a whole number >= 0, got {self.seed!r}")
        if self.distance_kpc is not None and not (math.isfinite(self.distance_kpc) and self.distance_kpc > 0):
            raise JaxtimingError(f"distance_kpc must be finite and > 0, got {self.distance_kpc}")
        if self.generator not in ("planewave", "fourier"):
            raise JaxtimingError(f"unknown generator {self.generator!r} (planewave, fourier)")
        if self.fit not in ("linear", "iterated"):
            raise JaxtimingError(f"fit must be 'linear' or 'iterated', got {self.fit!r}")
        if self.nonlinear and self.generator != "planewave":
            raise JaxtimingError("the iterated fit and phase-wrap emulation use the plane-wave generator")
        if self.n_iter < 1:
            raise JaxtimingError("n_iter must be at least 1")
        if self.path not in ("fast", "direct"):
            raise JaxtimingError(f"path must be 'fast' or 'direct', got {self.path!r}")
        if self.band is not None and not (len(self.band) == 2 and all(map(math.isfinite, self.band))
                                          and 0 < self.band[0] < self.band[1]):
            raise JaxtimingError(f"band must satisfy 0 < flo < fhi, got {self.band}")

        as_spectrum(self.spectrum)          # an unknown or malformed spectrum fails here
        if self.fitter not in ("wls", "gls"):
            raise JaxtimingError(f"fitter must be 'wls' or 'gls', got {self.fitter!r}")
        if self.noise_draw not in ("toas", "parameter"):
            raise JaxtimingError(f"noise_draw must be 'toas' or 'parameter', got {self.noise_draw!r}")
        if self.fitter == "wls" and (self.noise is not None or self.noise_draw != "toas"):
            raise JaxtimingError("noise and noise_draw apply to the GLS sweep only (fitter = 'gls')")
        if self.fitter == "gls":
            if self.noise is None or not str(self.noise):
                raise JaxtimingError("a GLS sweep needs a noise model: noise = 'par' or a noise file")
            if self.nonlinear or self.generator != "planewave":
                raise JaxtimingError("the GLS sweep uses the linearised fit and the plane-wave generator")

    def resolved(self) -> SweepConfig:
        """The configuration with the band filled in (explicit > the spectrum's > normal)."""
        if self.band is not None:
            return replace(self, band=tuple(float(b) for b in self.band))
        own = as_spectrum(self.spectrum).band
        return replace(self, band=tuple(own) if own is not None else BANDS["normal"])

    @property
    def nonlinear(self) -> bool:
        """The direct nonlinear path (iterated fit and/or phase-wrap emulation)."""
        return self.fit == "iterated" or self.phase_wrap

    def to_json(self) -> str:
        """JSON of the fields; the GLS fields only when not their defaults, so a WLS sweep's record
        (and its checkpoint fingerprint) holds the WLS fields only."""
        d = asdict(self)
        for k, v in _GLS_DEFAULTS.items():
            if d[k] == v:
                del d[k]
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> SweepConfig:
        """Build from a mapping (a TOML ``[sweep]`` table); unknown keys are an error."""
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise JaxtimingError(f"unknown [sweep] keys {unknown}")
        return cls(**dict(d))

    @classmethod
    def from_toml(cls, path, table: str = "sweep") -> SweepConfig:
        """Read the ``[table]`` of a TOML file."""
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
        if table not in doc:
            raise JaxtimingError(f"{path}: no [{table}] table")
        return cls.from_dict(doc[table])

    @classmethod
    def from_json(cls, text: str) -> SweepConfig:
        d = json.loads(text)
        d["amplitudes"] = tuple(d["amplitudes"])
        d["band"] = None if d["band"] is None else tuple(d["band"])
        return cls(**d)


_GLS_DEFAULTS = {"fitter": "wls", "noise": None, "noise_draw": "toas"}


def noise_keys(seed: int, ia: int, block: int, out):
    """The GLS noise keys of one RNG block (module notes): ``out`` (RNG_BLOCK, 3) uint32 rows
    (key data of stream ``spawn_key=(ia, block, 2)``, index in the block)."""
    key = np.random.SeedSequence(seed, spawn_key=(ia, block, 2)).generate_state(2, dtype=np.uint32)
    out[:, :2] = key
    out[:, 2] = np.arange(RNG_BLOCK, dtype=np.uint32)
    return out


def draw_inputs(seed: int, ia: int, block: int, n_sources: int, npar: int, dof: int, out=None):
    """Random inputs of the RNG_BLOCK realisations of one RNG block (see module notes):
    u (RNG_BLOCK, 3, K) uniforms, g (RNG_BLOCK, K) normals, z_par (RNG_BLOCK, npar) normals,
    z_chi (RNG_BLOCK, 2): a normal and a χ²(dof − 1) draw.  Written into ``out`` when given."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(ia, block))))
    nb = RNG_BLOCK
    if out is None:
        out = (np.empty((nb, N_UNIFORM, n_sources)), np.empty((nb, n_sources)), np.empty((nb, npar)),
               np.empty((nb, 2)))
    u, g, zp, zc = out
    rng.random(out=u)
    rng.standard_normal(out=g)
    rng.standard_normal(out=zp)
    zc[:, 0] = rng.standard_normal(nb)
    zc[:, 1] = rng.chisquare(dof - 1, nb)
    return out


def draw_gaussian_inputs(seed: int, ia: int, block: int, n_coef: int, npar: int, dof: int, out):
    """Random inputs of one RNG block for the Gaussian generator: ξ (RNG_BLOCK, n_coef) normals,
    then z_par and z_chi as :func:`draw_inputs`."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(ia, block))))
    xi, zp, zc = out
    rng.standard_normal(out=xi)
    rng.standard_normal(out=zp)
    zc[:, 0] = rng.standard_normal(RNG_BLOCK)
    zc[:, 1] = rng.chisquare(dof - 1, RNG_BLOCK)
    return out


def _pulsar_distance_m(psr, cfg) -> float:
    if not cfg.pulsar_term:
        return 0.0
    if cfg.distance_kpc is not None:
        return float(cfg.distance_kpc) * KPC_M
    px = psr.params.get("PX", 0.0)
    if not px > 0:
        raise JaxtimingError("the pulsar term needs a distance: the par file has no positive PX; "
                             "give distance_kpc or switch the pulsar term off")
    return KPC_M / px


def _chunk_runner(kern, cfg):
    if cfg.fitter == "gls" or isinstance(kern, GLSKernel):      # a wideband WLS sweep runs the GLS kernel
        return _jitted_runner("gls", cfg.path, (
            ("pulsar_term", bool(cfg.pulsar_term and float(kern.dist_m) > 0)), ("white", cfg.white),
            ("n_sources", cfg.sources), ("poly_sine", kern.poly_sine), ("noise_draw", cfg.noise_draw)))
    return _wls_chunk_runner(kern, cfg)


def _wls_chunk_runner(kern, cfg):
    """The jitted task program of a sweep's options.  The band, the pulsar distance and the
    spectrum's numbers are arguments (only the spectrum's kind is static) and the kernel's
    arrays are padded to bucket sizes, so the sweeps of a pulsar with the same fit share one
    program: the paper's table, grid, limit and leakage sweeps of a pulsar compile ~3 programs,
    not one each."""
    if cfg.generator == "fourier":
        return _jitted_runner(cfg.generator, cfg.path, (("white", cfg.white),))
    return _jitted_runner(cfg.generator, cfg.path, (
        ("pulsar_term", bool(cfg.pulsar_term and float(kern.dist_m) > 0)), ("white", cfg.white),
        ("n_sources", cfg.sources), ("poly_sine", kern.poly_sine)))


@functools.lru_cache(maxsize=64)
def _jitted_runner(generator, path, static):
    if generator == "fourier":
        fn = fourier_fast_batch if path == "fast" else fourier_direct_batch
    elif generator == "gls":
        fn = gls_fast_batch if path == "fast" else gls_direct_batch
    else:
        fn = fast_batch if path == "fast" else direct_batch
    kw = dict(static)

    @jax.jit
    def run(kern, spectrum, *arrays_and_amplitude):
        *arrays, amplitude = arrays_and_amplitude
        nb = arrays[0].shape[0] // INNER_BATCH
        xs = tuple(x.reshape(nb, INNER_BATCH, *x.shape[1:]) for x in arrays)
        if spectrum is None:
            out = jax.lax.map(lambda a: fn(kern, *a, amplitude, **kw), xs)
        else:
            out = jax.lax.map(lambda a: fn(kern, spectrum, *a, amplitude, **kw), xs)
        return tuple(o.reshape(nb * INNER_BATCH, *o.shape[2:]) for o in out)

    return run


class _TaskRunner:
    """Runs tasks (amplitude index, first, last realisation) of one sweep; lives in the main
    process or in a worker process."""

    def __init__(self, kern, cfg: SweepConfig, chunk: int, *, share: bool = False, npar: int | None = None,
                 dof: int | None = None):
        # npar/dof given: ``kern`` is already a shared-program kernel (a worker's copy)
        self.npar = kern.M.shape[1] if npar is None else int(npar)
        self.dof = int(kern.dof) if dof is None else int(dof)
        if share and npar is None and isinstance(kern, PulsarKernel):
            kern = _shared_program_kernel(kern)
        self.kern, self.cfg = kern, cfg
        self.padded = INNER_BATCH * math.ceil(chunk / INNER_BATCH)
        self.run = _chunk_runner(kern, cfg)
        self.spectrum = None if cfg.generator == "fourier" else as_spectrum(cfg.spectrum).shape()

    def inputs(self, task):
        ia, r0, r1 = task
        cfg, K = self.cfg, self.cfg.sources
        P = self.padded + RNG_BLOCK                 # room for a whole last block
        if cfg.generator == "fourier":
            arrs = (np.empty((P, self.kern.n_coef)), np.empty((P, self.npar)), np.empty((P, 2)))
        else:
            arrs = (np.empty((P, N_UNIFORM, K)), np.empty((P, K)), np.empty((P, self.npar)), np.empty((P, 2)))
        for i, b in enumerate(range(r0 // RNG_BLOCK, -(-r1 // RNG_BLOCK))):
            sl = slice(i * RNG_BLOCK, (i + 1) * RNG_BLOCK)
            seg = tuple(a[sl] for a in arrs)
            if cfg.generator == "fourier":
                draw_gaussian_inputs(cfg.seed, 0 if cfg.common_random else ia, b, self.kern.n_coef,
                                     self.npar, self.dof, out=seg)
            else:
                draw_inputs(cfg.seed, 0 if cfg.common_random else ia, b, K, self.npar, self.dof, out=seg)
        n = r1 - r0
        for a in arrs:                              # rows past the task's last realisation
            a[n:] = 0.0
        arrs[-1][n:, 1] = 1.0                       # harmless χ² padding
        arrs = [a[:self.padded] for a in arrs]
        extra = self.kern.M.shape[1] - self.npar    # a shared-program kernel's zero parameters
        if extra:
            arrs[-2] = np.pad(arrs[-2], ((0, 0), (0, extra)))
        return arrs

    def dispatch(self, task):
        """Start a task (asynchronously: JAX returns before the work is done)."""
        arrs = self.inputs(task)
        # device_put, not jnp.asarray: ~4x faster for these host arrays on the CPU backend
        return task, self.run(self.kern, self.spectrum, *[jax.device_put(a) for a in arrs],
                              jnp.asarray(self.cfg.amplitudes[task[0]])), self.npar

    @staticmethod
    def collect(pending):
        task, res, k = pending
        n = task[2] - task[1]
        return task, {"offset": np.asarray(res[0])[:n, :k], "formal_error_scaled": np.asarray(res[1])[:n, :k],
                      "chi2": np.asarray(res[2])[:n], "wrms_us": np.asarray(res[3])[:n]}


class _SharedAmplitudeRunner(_TaskRunner):
    """Tasks of a ``common_random`` sweep on the fast linearised WLS path
    (:func:`shares_amplitudes`), a realisation range at a time.  Every amplitude of the range
    draws the same inputs, and the background's fitted offsets and post-fit residual are linear
    in the amplitude A, so the range's sources are accumulated once, at A = 1, and each
    amplitude's outputs follow on the host: offsets A·δp₁ + δp_white and
    χ² = (A·√χ²₁ + z₁)² + χ²(dof − 1) (:func:`finish_amplitudes`).
    The results equal the per-amplitude computation to rounding; a range costs one task of
    the independent-amplitude sweep, not one per amplitude."""

    def __init__(self, kern, cfg: SweepConfig, chunk: int, *, share: bool = False):
        super().__init__(kern, replace(cfg, white=False), chunk, share=share)
        self.cfg = cfg                      # the draws and the finish are the sweep's own
        self.L = np.asarray(self.kern.L)
        self.fe = np.asarray(self.kern.formal_error)
        self.weight_sum = float(np.sum(np.asarray(self.kern.weights)))

    def dispatch(self, group):
        """Start the accumulation of ``group`` (tasks of one realisation range)."""
        arrs = self.inputs(group[0])        # common random numbers: the same for every amplitude
        res = self.run(self.kern, self.spectrum, *[jax.device_put(a) for a in arrs], jnp.asarray(1.0))
        return group, res, arrs[-2], arrs[-1]

    def collect(self, pending):
        """(task, part) of each task of the group, made as they are read (one amplitude's
        arrays at a time beside the results)."""
        group, res, z_par, z_chi = pending
        n, k = group[0][2] - group[0][1], self.npar
        dp1, chi1 = np.asarray(res[0])[:n], np.asarray(res[2])[:n]
        white = self.cfg.white
        dpw = z_par[:n] @ self.L.T if white else None
        outs = finish_amplitudes((self.cfg.amplitudes[t[0]] for t in group), dp1, chi1, dpw, z_chi[:n], self.fe,
                                 self.dof, self.weight_sum, white)
        for task, (dp, scaled, chi2, wrms) in zip(group, outs):
            yield task, {"offset": dp[:, :k], "formal_error_scaled": scaled[:, :k], "chi2": chi2, "wrms_us": wrms}


def shares_amplitudes(cfg: SweepConfig, psr=None) -> bool:
    """Whether a sweep's amplitudes share one accumulation of the sources
    (:class:`_SharedAmplitudeRunner`; the array sweep's tasks likewise): common random numbers
    on the fast linearised WLS path (plane-wave or Gaussian generator; ``psr``, when given,
    with narrowband TOAs)."""
    return bool(cfg.common_random and cfg.path == "fast" and not cfg.nonlinear and cfg.fitter == "wls"
                and not getattr(psr, "is_wideband", False))


class _GLSTaskRunner(_TaskRunner):
    """Tasks of a GLS sweep: the plane-wave inputs of :class:`_TaskRunner` plus the noise keys
    (stream 2, module notes) of every realisation."""

    def inputs(self, task):
        arrs = super().inputs(task)
        ia, r0, r1 = task
        keys = np.zeros((self.padded + RNG_BLOCK, 3), dtype=np.uint32)
        if self.cfg.noise_draw == "toas":
            for i, b in enumerate(range(r0 // RNG_BLOCK, -(-r1 // RNG_BLOCK))):
                noise_keys(self.cfg.seed, 0 if self.cfg.common_random else ia, b,
                           keys[i * RNG_BLOCK:(i + 1) * RNG_BLOCK])
            keys[r1 - r0:] = 0
        return arrs + [keys[:self.padded]]


class _NonlinearRunner(_TaskRunner):
    """Tasks of the nonlinear options (in this process): explicit residuals, explicit white
    noise (its own random stream, spawn_key (ia, block, 1)), iterated refits."""

    def __init__(self, psr, kern, cfg, chunk):
        self.kern, self.cfg = kern, cfg
        self.padded = INNER_BATCH * math.ceil(min(chunk, cfg.realisations) / INNER_BATCH)   # no task is longer
        self.npar = kern.M.shape[1]
        self.dof = int(kern.dof)
        self.ntoa = kern.M.shape[0]
        model = NonlinearModel(psr)
        self.spectrum = as_spectrum(cfg.spectrum).shape()
        kw = dict(pulsar_term=bool(cfg.pulsar_term and float(kern.dist_m) > 0),
                  poly_sine=kern.poly_sine, n_sources=cfg.sources, n_iter=cfg.n_iter if cfg.fit == "iterated" else 1,
                  phase_wrap=cfg.phase_wrap, with_white=cfg.white)

        @jax.jit
        def run(kern, spectrum, u, g, white, amplitude):
            nb = u.shape[0] // INNER_BATCH
            xs = tuple(x.reshape(nb, INNER_BATCH, *x.shape[1:]) for x in (u, g, white))
            out = jax.lax.map(lambda a: nonlinear_batch(model, kern, *a, amplitude, spectrum=spectrum, **kw), xs)
            return tuple(o.reshape(nb * INNER_BATCH, *o.shape[2:]) for o in out)

        self.run = run

    def inputs(self, task):
        u, g, _, _ = super().inputs(task)
        ia, r0, r1 = task
        white = np.zeros((self.padded + RNG_BLOCK, self.ntoa))
        for i, b in enumerate(range(r0 // RNG_BLOCK, -(-r1 // RNG_BLOCK))):
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
                self.cfg.seed, spawn_key=(0 if self.cfg.common_random else ia, b, 1))))
            rng.standard_normal(out=white[i * RNG_BLOCK:(i + 1) * RNG_BLOCK])
        white[r1 - r0:] = 0.0
        return [u, g, white[:self.padded]]

    @staticmethod
    def collect(pending):
        task, res = pending[:2]
        n = task[2] - task[1]
        names = ("offset", "formal_error", "formal_error_scaled", "chi2", "wrms_us", "phase_ok", "peak_gwb_s")
        return task, {k: np.asarray(v)[:n] for k, v in zip(names, res)}


_WORKER = register("montecarlo.worker_runners", {})


def _worker_init():
    """Nothing to run: unpickling this initializer imports this module, hence jaxtiming (float64)
    and the kernel's imports, the slow part of a worker's start (the pool starts early so that
    they overlap the set-up)."""

def _worker_tasks(job):
    """Run a list of tasks in a worker, drawing the inputs of the next task while the current
    one runs.  The kernel travels with the job and is cached per sweep."""
    key, kind, arrays, static, cfg_json, chunk, (npar, dof), tasks = job
    if key not in _WORKER:
        _WORKER.clear()
        kern = kind.tree_unflatten(static, [jax.tree_util.tree_map(jnp.asarray, a) for a in arrays])
        wcfg = SweepConfig.from_json(cfg_json)
        _WORKER[key] = (_GLSTaskRunner if wcfg.fitter == "gls" else _TaskRunner)(kern, wcfg, chunk, npar=npar,
                                                                                   dof=dof)
    return list(pipelined(_WORKER[key], tasks))


def pipelined(runner, tasks):
    """(task, part) of each of ``tasks`` (any iterable, read lazily) run by ``runner``
    (``dispatch``/``collect``): the inputs of the next task are drawn while one runs (JAX
    dispatch is asynchronous).  The one loop of every executor in this process or a worker's."""
    pending = None
    for task in itertools.chain(tasks, [None]):
        nxt = runner.dispatch(task) if task is not None else None
        if pending is not None:
            yield runner.collect(pending)
        pending = nxt


class _WorkerPool:
    """The spawned worker processes of this process's sweeps, kept between sweeps.

    A sweep with ``workers = n`` runs its tasks in this process and in ``n − 1`` pool processes.
    Starting a process costs its imports (jax, jaxtiming: ~3 s of CPU, competing on a small
    machine with the sweep's own set-up) and its first program (read from the persistent
    compilation cache); the pool is therefore started once, early (its imports overlap the first
    sweep's set-up), and reused by every later sweep of the process — the paper's grid, limit
    and band sweeps of both pulsars start it once, not once each.  It grows when a sweep asks
    for more processes, is closed at exit (:func:`close_worker_pool`) and is replaced after a
    sweep that failed or was interrupted (its processes may be mid-task)."""

    def __init__(self):
        self.pool, self.size = None, 0

    def get(self, n: int):
        """A pool of at least ``n`` processes (None for ``n`` < 1)."""
        if n < 1:
            return None
        if self.pool is None or self.size < n:
            self.close()
            self.pool, self.size = mp.get_context("spawn").Pool(n, initializer=_worker_init), n
        return self.pool

    def close(self):
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
        self.pool, self.size = None, 0


_POOL = _WorkerPool()
atexit.register(_POOL.close)


def close_worker_pool() -> None:
    """Stop the worker processes kept for this process's sweeps (also done at exit)."""
    _POOL.close()


def available_memory_bytes() -> int:
    """MemAvailable from /proc/meminfo (Linux), else 4 GB."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 4 * 1024**3


def auto_chunk(cfg: SweepConfig, ntoa: int, npar: int, workers: int = 1) -> int:
    """Realisations per task from the free memory: each worker may use an eighth of the
    available memory (at most 512 MB) for its inputs and intermediates, estimated as 4 copies of
    a realisation's inputs (plane wave: 4 numbers a source; nonlinear: also the residuals and
    design matrices).  A multiple of RNG_BLOCK, at most all realisations of one amplitude."""
    per = 8 * 4 * (4 * cfg.sources + npar + 2)
    if cfg.nonlinear:
        per += 8 * 6 * ntoa * (npar + 4)
    if cfg.fitter == "gls" and cfg.noise_draw == "toas":
        per += 8 * 8 * ntoa                 # the noise draws and their fit, a few N-vectors each
    budget = min(512 * 1024**2, available_memory_bytes() // (8 * max(1, workers)))
    n = max(RNG_BLOCK, (budget // per) // RNG_BLOCK * RNG_BLOCK)
    return int(min(n, RNG_BLOCK * math.ceil(cfg.realisations / RNG_BLOCK)))


def default_workers() -> int:
    """Worker processes for a sweep: the CPU cores available (XLA:CPU runs the kernel's
    element-wise loops on one thread, so processes are what uses several cores)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def sweep(psr, cfg: SweepConfig, *, chunk: int | None = None, store=None, progress=None,
          t_s=None, workers: int = 1, M=None, share_programs: bool = False, noise=None):
    """Run the grid for one pulsar.

    Parameters
    ----------
    psr : jaxtiming.pulsar.Pulsar
    cfg : SweepConfig
    chunk : realisations per task (a multiple of RNG_BLOCK; default :func:`auto_chunk`, from the
        free memory, at most all realisations of one amplitude).
    store : :class:`jaxtiming.montecarlo.PartStore`, optional — completed tasks are written there
        and tasks already there are loaded instead of recomputed (checkpoint/resume).
    progress : callable(done, total), optional.
    t_s : TOA times [s] (default: TDB seconds from PEPOCH).
    workers : processes to spread the tasks over (1: this process, with the draws of the next
        task overlapping the current one).  Results do not depend on it.
    M : the pulsar's design matrix (N, npar), when already at hand (default: computed).
    share_programs : pad the plane-wave kernel (zeros: exact) so that this pulsar's sweeps over
        other bands and fits run one compiled program (:func:`_shared_program_kernel`): fewer
        compilations for many small sweeps, more work for a narrow band's.  Results do not depend on it.
    noise : :class:`~jaxtiming.noise.NoiseModel` of the pulsar's TOAs, for ``cfg.fitter == "gls"``
        (its covariance is the GLS fit's and its draws the injected noise; ``cfg.noise`` names
        where it came from, for the record).  Given with the WLS fitter: an error.

    Returns
    -------
    dict of numpy arrays: ``offset``, ``formal_error``, ``formal_error_scaled`` (A, R, npar),
    ``chi2``, ``wrms_us``, ``phase_ok`` (A, R), plus ``parameters``, ``amplitudes``, ``timing``;
    with the nonlinear options also ``peak_gwb_s`` (A, R): the largest |GWB residual| over the
    TOAs of each realisation [s] (where residuals taken modulo the period wrap: > half a period).
    """
    cfg.validate()
    cfg = cfg.resolved()
    if (noise is not None) != (cfg.fitter == "gls"):
        raise JaxtimingError("a GLS sweep (fitter = 'gls') needs its noise model: sweep(psr, cfg, noise=NoiseModel)"
                             if noise is None else "sweep(noise=...) needs fitter = 'gls' (the WLS sweep "
                             "weights by the TOA uncertainties)")
    if noise is not None and noise.ntoa != len(psr.toas):
        raise JaxtimingError(f"sweep of {psr.name}: the noise model has {noise.ntoa} TOAs, the pulsar {len(psr.toas)}")
    t0 = time.perf_counter()
    A, R = len(cfg.amplitudes), cfg.realisations
    if chunk is None:
        chunk = auto_chunk(cfg, len(psr.toas), len(psr.fit_names), workers)
    n_tasks_max = A * math.ceil(R / chunk)
    # the nonlinear paths and a shared-amplitude sweep (its work is one task a realisation range) run here
    workers = 1 if cfg.nonlinear or shares_amplitudes(cfg, psr) else max(1, min(int(workers), n_tasks_max))
    pool = _POOL.get(workers - 1)           # started now: its imports overlap the set-up
    try:
        return _sweep(psr, cfg, chunk, store, progress, t_s, workers, pool, t0, M, share_programs, noise)
    except BaseException:
        if pool is not None:                # its processes may be mid-task: a fresh pool next time
            _POOL.close()
        raise


def _sweep(psr, cfg, chunk, store, progress, t_s, workers, pool, t0, M=None, share=False, noise=None):
    if t_s is None:
        t_s = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    M = psr.design_matrix() if M is None else np.asarray(M, dtype=np.float64)
    if M.shape != (len(psr.toas), len(psr.fit_names)):
        raise JaxtimingError(f"sweep of {psr.name}: design matrix of shape {M.shape}, expected "
                             f"({len(psr.toas)}, {len(psr.fit_names)})")
    wideband = bool(getattr(psr, "is_wideband", False))
    if wideband and (cfg.nonlinear or cfg.generator != "planewave"):
        raise JaxtimingError(f"sweep of {psr.name}: a wideband pulsar's sweep is the linearised plane-wave one "
                             "(no --nonlinear, --generator fourier)")
    if wideband:
        # the joint fit of both blocks (jaxtiming.fit.fit): the stacked [time; DM] design matrix and
        # covariance; the background moves the TOA rows only, the noise draws include the DM
        # measurements' noise.  A WLS sweep is the GLS with the white covariance (the same fit).
        _, _, _, Md = psr.wideband_blocks()
        M = np.vstack([M, Md])
        noise = stack_dm_rows(noise if noise is not None else noise_model_for(psr, resolve_noise("white", psr)),
                              psr.dm_sigma)
        kern = build_gls_kernel(M, noise, np.concatenate([t_s, t_s]), tuple(cfg.band),
                                dist_m=_pulsar_distance_m(psr, cfg),
                                gw_rows=np.concatenate([np.ones(len(t_s), bool), np.zeros(len(t_s), bool)]))
    elif cfg.fitter == "gls":
        kern = build_gls_kernel(M, noise, t_s, tuple(cfg.band), dist_m=_pulsar_distance_m(psr, cfg))
    elif cfg.generator == "fourier":
        kern = build_fourier_kernel(M, psr.toas.error_us * 1e-6, t_s, tuple(cfg.band), as_spectrum(cfg.spectrum),
                                    pulsar_term=cfg.pulsar_term, n_freqs=cfg.n_freqs)
    else:
        kern = build_kernel(M, psr.toas.error_us * 1e-6, t_s, tuple(cfg.band),
                            dist_m=_pulsar_distance_m(psr, cfg))
    npar = M.shape[1]
    A, R = len(cfg.amplitudes), cfg.realisations
    if chunk % RNG_BLOCK or chunk < 1:
        raise JaxtimingError(f"chunk must be a positive multiple of {RNG_BLOCK} realisations, got {chunk}")
    shared = shares_amplitudes(cfg, psr)
    if shared:                  # a realisation range's tasks together: one accumulation serves them
        tasks = [(ia, r0, min(r0 + chunk, R)) for r0 in range(0, R, chunk) for ia in range(A)]
    else:
        tasks = [(ia, r0, min(r0 + chunk, R)) for ia in range(A) for r0 in range(0, R, chunk)]
    out = {k: np.empty((A, R, npar)) for k in ("offset", "formal_error_scaled", "formal_error")}
    out.update({k: np.empty((A, R)) for k in ("chi2", "wrms_us")})
    out["phase_ok"] = np.ones((A, R), dtype=bool)
    if cfg.nonlinear:           # its residuals are explicit: their largest |value| too
        out["peak_gwb_s"] = np.zeros((A, R))
    if not cfg.nonlinear:       # the linearised fit's formal errors are the same everywhere
        out["formal_error"][...] = np.asarray(kern.formal_error)
    ledger = TaskLedger(tasks, lambda t, part: _put(out, t, part), store=store, progress=progress, t0=t0)
    todo, finish, setup_s = ledger.todo, ledger.finish, ledger.setup_s

    runner_cls = _GLSTaskRunner if cfg.fitter == "gls" or wideband else _TaskRunner
    if cfg.nonlinear:
        runner = _NonlinearRunner(psr, kern, cfg, chunk)
    elif shared:
        runner = _SharedAmplitudeRunner(kern, cfg, chunk, share=share)
    else:
        runner = runner_cls(kern, cfg, chunk, share=share)      # pool workers get its (padded) kernel
    in_pool, passes = 0, len(todo)
    if shared:
        groups = [list(g) for _, g in itertools.groupby(todo, key=lambda t: t[1:])]
        passes = len(groups)
        for parts in pipelined(runner, groups):
            for task, part in parts:
                finish(task, part)
    elif cfg.nonlinear or pool is None or len(todo) <= 1:
        _run_here(runner, todo, finish)
    else:
        in_pool = _run_shared(runner, kern, cfg, chunk, todo, finish, pool, workers)
    out["parameters"] = tuple(psr.fit_names)
    out["amplitudes"] = np.asarray(cfg.amplitudes)
    out["timing"] = {"setup_s": setup_s, "first_task_s": ledger.first_s or 0.0,
                     "total_s": time.perf_counter() - t0, "workers": workers, "tasks_in_pool": in_pool,
                     "rank": kern.rank, "tasks": len(tasks), "source_passes": passes,
                     **({"fitter": "gls", "noise_draw": cfg.noise_draw} if cfg.fitter == "gls" else {}),
                     **({"n_cheb": kern.n_cheb} if hasattr(kern, "n_cheb") else {"n_coef": kern.n_coef})}
    return out


#: (n_cheb, rank) of the largest plane-wave expansion built for each recent TOA set (the times'
#: hash and count), for :func:`_shared_program_kernel`
_SHARED_SHAPES = BoundedCache("montecarlo.shared_program_shapes", max_items=64)


def _shared_program_kernel(kern):
    """``kern`` padded (:func:`~jaxtiming.montecarlo._kernel.pad_kernel`) to a multiple of 8
    parameters and to the Chebyshev terms and rank of the largest expansion built for the same
    TOAs so far: a pulsar's sweeps with and without XDOT and over narrow or ultralow bands then
    run the program of its first, normal-band sweep."""
    key = fingerprint(np.asarray(kern.tau))
    nc, rk = _SHARED_SHAPES.get(key, (0, 0))
    nc, rk = max(nc, kern.n_cheb), max(rk, int(kern.Y.shape[0]))
    _SHARED_SHAPES.put(key, (nc, rk))
    return pad_kernel(kern, 8 * math.ceil(kern.M.shape[1] / 8), nc, rk)


def _run_here(runner, tasks, finish):
    """Run ``tasks`` in this process, drawing the inputs of the next task while one runs."""
    for task, part in pipelined(runner, tasks):
        finish(task, part)


def _run_shared(runner, kern, cfg, chunk, todo, finish, pool, workers):
    """Run ``todo`` in this process and in ``workers − 1`` pool processes, all taking tasks from
    one queue: this process starts at once (its program is compiled), a pool process joins when
    it is ready.  A pool process takes several tasks at a time (its jobs carry the kernel), fewer
    as the queue empties, so that all finish together.  Every result is finished here, in this
    thread (checkpoints, progress); the results do not depend on who ran which task."""
    head = _job_head(runner, kern, cfg, chunk)
    lock, left, results = threading.Lock(), list(reversed(todo)), queue.Queue()
    in_pool = 0

    def take(n):
        with lock:
            n = min(len(left), n)
            return [left.pop() for _ in range(n)]

    def feed():
        try:
            while True:
                tasks = take(max(1, min(8, len(left) // (4 * workers))))
                if not tasks:
                    break
                results.put(pool.apply(_worker_tasks, (head + (tasks,),)))
        except BaseException as e:          # re-raised in this thread
            results.put(e)
        finally:
            results.put(None)

    feeders = [threading.Thread(target=feed, daemon=True, name=f"jaxtiming-sweep-feed-{i}")
               for i in range(workers - 1)]
    for f in feeders:
        f.start()

    def drain(block):
        nonlocal running, in_pool
        while running:
            try:
                item = results.get(block=block)
            except queue.Empty:
                return
            if item is None:
                running -= 1
            elif isinstance(item, BaseException):
                raise item
            else:
                in_pool += len(item)
                for task, part in item:
                    finish(task, part)
            block = block and running > 0 and not left

    def mine():                             # this process's tasks, one at a time from the queue
        while task := take(1):
            yield task[0]

    running = len(feeders)
    try:
        for task, part in pipelined(runner, mine()):
            finish(task, part)
            drain(block=False)
        drain(block=True)
    except BaseException:
        with lock:                          # the feeders stop taking tasks (the pool is replaced)
            left.clear()
        raise
    for f in feeders:
        f.join()
    return in_pool


def _job_head(runner, kern, cfg, chunk):
    """What a pool process needs to run tasks of this sweep (a job is this plus its tasks, for
    :func:`_worker_tasks`): the runner's kernel as arrays, the configuration, the task size."""
    leaves, static = runner.kern.tree_flatten()
    arrays = [jax.tree_util.tree_map(np.asarray, x) for x in leaves]
    key = f"{os.getpid()}-{id(kern)}-{time.time()}"
    return key, type(runner.kern), arrays, static, cfg.to_json(), chunk, (runner.npar, runner.dof)


def _put(out, task, part):
    ia, r0, r1 = task
    for k, v in part.items():
        out[k][ia, r0:r1] = v


register("montecarlo.jitted_runners", _jitted_runner)
