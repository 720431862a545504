"""Array mode: one GW background shared by every pulsar of a timing array, each pulsar refitted.

One realisation draws ONE Tempo2 GWbkgrd source set (:class:`jaxtiming.gwb.planewave.Sources`:
directions, frequencies, phases, A+ and Ax) and evaluates its residuals at every TOA of every
pulsar from ONE common time origin (``ref_mjd``, TDB), so the injected residuals are
Hellings–Downs correlated across the array (earth term; the pulsar terms add the diagonal).
Every pulsar is then fitted with its own linearised WLS.  Two paths give the same numbers
(``cfg.path``): the direct path evaluates every source at every TOA (explicit residuals, mean
over the real TOAs removed, ``δp = P R``); the exact fast path (default,
:mod:`jaxtiming.montecarlo._array_fast`) expands the shared sources once in Chebyshev polynomials and maps
them through a small per-pulsar basis (~40x faster on a 65-pulsar array).  White noise is
drawn per pulsar and realisation where it is exact in distribution, as in
:mod:`jaxtiming.montecarlo._kernel`: its fitted part is ``L z`` (``L Lᵀ = (MᵀWM)⁻¹``) and
χ² = (|u| + z₁)² + χ²_{dof−1}, u the GWB's whitened post-fit residual.

Layout.  Pulsars with different TOA and parameter counts are padded to (N_max, npar_max):
padded TOAs have zero weight and zero columns of P, padded parameters zero rows.  Results carry
an explicit pulsar axis: ``offset`` and ``formal_error_scaled`` are (P, A, R, npar_max) with NaN
in each pulsar's padded parameters, ``chi2`` and ``wrms_us`` (P, A, R), ``formal_error``
(P, npar_max) (the linearised fit's errors do not depend on the realisation); with several
``spectra`` a leading spectrum axis S is added.  Batching order inside the kernel:
(realisation, pulsar, toa).

Randomness.  The inputs of the realisations [50 b, 50 b + 50) of spectrum s and amplitude index
ia come from ``Generator(PCG64(SeedSequence(seed, spawn_key=(s, ia, b))))`` (``ia`` → 0 with
``common_random``).  A task is (s, amplitude range, realisation range aligned to 50) and draws
exactly the union of its blocks, so the results do not depend on the chunking, the executor
(one process, sharded devices, Dask workers) or the order in which tasks finish.

Executors.  ``devices`` shards the realisation axis of every task over the local JAX devices
(``jax.shard_map`` over a 1-D mesh, kernel arrays replicated); ``dask`` (see
:mod:`jaxtiming.montecarlo._dask`) sends the tasks to Dask workers.  Transforms: the batch functions
are pure and jit/vmap-safe; the kernel is built on the host once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, SingleDeviceSharding
from jax.sharding import PartitionSpec as PS

from jaxtiming.constants import KPC_M
from jaxtiming.errors import JaxtimingError
from jaxtiming.fit import check_degeneracy, wls_factor
from jaxtiming.gwb.fourier import batched_sinusoid_sum, demean
from jaxtiming.gwb.orf import unit_vector
from jaxtiming.gwb.planewave import gwbkgrd_sources, reduced_amplitude, source_bracket
from jaxtiming.gwb.spectra import as_spectrum
from jaxtiming.montecarlo._array_fast import array_fast_batch, build_array_basis
from jaxtiming.montecarlo._checkpoint import PartStore, TaskLedger
from jaxtiming.montecarlo._dask import run_dask
from jaxtiming.montecarlo._kernel import finish_amplitudes, white_finish
from jaxtiming.montecarlo._sweep import (
    INNER_BATCH,
    RNG_BLOCK,
    SweepConfig,
    _pulsar_distance_m,
    pipelined,
    shares_amplitudes,
)

__all__ = ["ArrayKernel", "build_array_kernel", "sweep_array", "array_batch", "array_residuals",
           "draw_array_inputs", "injected_residuals", "inject_array_residuals", "ArrayPartStore", "array_tasks"]

#: random uniforms per source: cos θ, φ, log-frequency fraction, phase
N_UNIFORM = 4
TWO_PI = 2.0 * math.pi


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class ArrayKernel:
    """Stacked, padded arrays of P pulsars (a pytree; leading axis = pulsar).

    tau (P, N) times [s] from the common origin; mask (P, N) real TOAs; P (P, npar, N) residual →
    offsets; M (P, N, npar); weights (P, N) 1/σ² (0 on padding); L (P, npar, npar) Cholesky
    factor of (MᵀWM)⁻¹; formal_error (P, npar); dof (P,); dirs (P, 3) unit vectors; dists (P,) [m]
    (0: no pulsar term).
    """

    tau: jax.Array
    mask: jax.Array
    P: jax.Array
    M: jax.Array
    weights: jax.Array
    L: jax.Array
    formal_error: jax.Array
    dof: jax.Array
    dirs: jax.Array
    dists: jax.Array

    def tree_flatten(self):
        return (self.tau, self.mask, self.P, self.M, self.weights, self.L, self.formal_error, self.dof,
                self.dirs, self.dists), None

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch)

    @property
    def n_pulsars(self) -> int:
        return int(self.P.shape[0])

    @property
    def npar(self) -> int:
        return int(self.P.shape[1])

    def to_numpy(self) -> dict:
        return {k: np.asarray(v) for k, v in zip(_FIELDS, self.tree_flatten()[0])}

    @classmethod
    def from_numpy(cls, d: dict) -> ArrayKernel:
        return cls(*(jnp.asarray(d[k]) for k in _FIELDS))


_FIELDS = ("tau", "mask", "P", "M", "weights", "L", "formal_error", "dof", "dirs", "dists")



#: distance [kpc] at which an array's pulsar term is drawn for a pulsar without a positive PX (the
#: impact report's Monte-Carlo check and a simulated release use it): only the pulsar term's phase
#: depends on it, and for L ≫ c/f (1 kpc = 3.1e19 m against c/1e-9 Hz = 3.0e17 m) the pulsar terms
#: are uncorrelated between pulsars and with the earth term whatever L is
DEFAULT_DISTANCE_KPC = 1.0

def _check_config(cfg) -> None:
    cfg.validate()
    if cfg.generator != "planewave":
        raise JaxtimingError("array mode uses the plane-wave generator (generator = 'planewave')")
    if cfg.nonlinear:
        raise JaxtimingError("array mode fits the linearised model: fit = 'linear', no phase_wrap")


def build_array_kernel(pulsars, cfg, *, ref_mjd: float | None = None, maps=None):
    """Host-side set-up: design matrices, WLS factors and padded arrays of all pulsars.

    Returns ``(kernel, info)``; ``info`` holds ``names``, ``parameters`` (tuple per pulsar),
    ``ntoa``, ``npar`` and ``ref_mjd`` (the common time origin, TDB MJD: default the integer
    day nearest the middle of all TOAs).

    ``maps`` (optional, one per pulsar): instead of each pulsar's WLS fit, any fixed linear maps
    of its residuals — a dict with ``names`` (k,), ``P`` (k, N) [row units per s], ``noise_cov``
    (k, k) the covariance of ``P n`` for the pulsar's noise n, ``formal_error`` (k,), and
    optionally ``distance_m`` (the pulsar term's distance; default from PX as without maps).  The
    sweep then reports δp = P r_gw + (a draw of N(0, noise_cov)): exact in distribution for
    Gaussian noise of any covariance (white, ECORR, red), and the same background for every row
    (several fits of one pulsar can be stacked as rows).  χ², wrms and the scaled formal errors
    belong to a least-squares fit and are NaN for such a kernel (``info["maps"]`` is True).
    """
    pulsars = list(pulsars)
    if not pulsars:
        raise JaxtimingError("array mode needs at least one pulsar")
    names = [p.name for p in pulsars]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise JaxtimingError(f"array mode: pulsar(s) given twice: {', '.join(dup)}")
    tdb = [_tdb_days(p) for p in pulsars]
    if ref_mjd is None:
        lo = min(float((i + f).min()) for i, f in tdb)
        hi = max(float((i + f).max()) for i, f in tdb)
        ref_mjd = float(round(0.5 * (lo + hi)))
    ref_i = int(math.floor(ref_mjd))
    ref_f = ref_mjd - ref_i
    nt = [len(i) for i, _ in tdb]
    if maps is not None:
        maps = list(maps)
        if len(maps) != len(pulsars):
            raise JaxtimingError(f"array mode: {len(maps)} maps for {len(pulsars)} pulsars")
        for psr, mp in zip(pulsars, maps):
            if np.shape(mp["P"]) != (len(mp["names"]), _ntoa(psr)):
                raise JaxtimingError(f"{psr.name}: map P has shape {np.shape(mp['P'])}, expected "
                                     f"({len(mp['names'])}, {_ntoa(psr)})")
    npar = [len(mp["names"]) for mp in maps] if maps is not None else [len(p.fit_names) for p in pulsars]
    Pn, N, K = len(pulsars), max(nt), max(npar)
    arr = {"tau": np.zeros((Pn, N)), "mask": np.zeros((Pn, N)), "P": np.zeros((Pn, K, N)),
           "M": np.zeros((Pn, N, K)), "weights": np.zeros((Pn, N)), "L": np.zeros((Pn, K, K)),
           "formal_error": np.zeros((Pn, K)), "dof": np.zeros(Pn), "dirs": np.zeros((Pn, 3)),
           "dists": np.zeros(Pn)}
    for i, psr in enumerate(pulsars):
        n, k = nt[i], npar[i]
        if maps is not None:
            _put_map(arr, i, maps[i], n, psr.name)
        elif n <= k:
            raise JaxtimingError(f"{psr.name}: {n} TOAs cannot fit {k} parameters")
        else:
            _put_wls(arr, i, psr, n, k)
        arr["mask"][i, :n] = 1.0
        arr["tau"][i, :n] = (tdb[i][0] - ref_i) * 86400.0 + (tdb[i][1] - ref_f) * 86400.0
        arr["dirs"][i] = _direction(psr)
        dist = maps[i].get("distance_m") if maps is not None else None
        arr["dists"][i] = (0.0 if not cfg.pulsar_term else float(dist)) if dist is not None \
            else _pulsar_distance_m(psr, cfg)
    params = (tuple(tuple(mp["names"]) for mp in maps) if maps is not None
              else tuple(tuple(p.fit_names) for p in pulsars))
    info = {"names": tuple(names), "parameters": params,
            "ntoa": tuple(nt), "npar": tuple(npar), "ref_mjd": float(ref_mjd), "maps": maps is not None}
    return ArrayKernel.from_numpy(arr), info


def _is_member(p) -> bool:
    """Whether ``p`` is an array member without a jaxtiming Pulsar's TOAs (a Feather member:
    ``name``, ``t_mjd`` (TDB MJD), ``direction``, ``ntoa``, ``distance_kpc``); such a member
    enters only the background's injection (:func:`inject_array_residuals`), never a fit."""
    return not hasattr(p, "toas")


def _ntoa(p) -> int:
    return int(p.ntoa) if _is_member(p) else len(p.toas)


def _tdb_days(p):
    """(integer, fraction) TDB MJD of the TOAs."""
    if _is_member(p):
        t = np.asarray(p.t_mjd, dtype=np.float64)
        i = np.floor(t)
        return i, t - i
    return np.asarray(p.toas.tdb_int, dtype=np.float64), np.asarray(p.toas.tdb_frac, dtype=np.float64)


def _direction(p):
    if _is_member(p):
        d = np.asarray(p.direction, dtype=np.float64)
        return d / np.linalg.norm(d)
    return np.asarray(unit_vector(p.params["RAJ"] * math.pi / 12.0, p.params["DECJ"] * math.pi / 180.0))


def pulsar_term_distance_kpc(p):
    """The pulsar term's distance [kpc]: 1/PX (par file), the member's ``distance_kpc`` (a Feather
    file's ``pdist``); ``None`` where not positive."""
    d = p.distance_kpc if _is_member(p) else (1.0 / p.params["PX"] if p.params.get("PX", 0.0) > 0 else None)
    return d if d is not None and d > 0 else None


def _put_map(arr, i, mp, n, name):
    """Row i of the kernel from a linear map (see :func:`build_array_kernel`): weights and M stay
    zero, so the fast path's χ² basis is empty; L is the symmetric square root of noise_cov."""
    k = len(mp["names"])
    C = np.asarray(mp["noise_cov"], dtype=np.float64)
    # rows in par-file units span ~30 decades (F1 against PX): decompose the correlation matrix
    # D⁻¹ C D⁻¹, whose round-off is relative, and scale back, L = D L̃
    d = np.sqrt(np.clip(np.diag(C), 0.0, None))
    dd = np.where(d > 0, d, 1.0)
    R = C / np.outer(dd, dd)
    w, V = np.linalg.eigh(0.5 * (R + R.T))
    if w.min() < -1e-9 * max(w.max(), 0.0):
        raise JaxtimingError(f"{name}: the noise covariance of the maps is not positive semi-definite")
    arr["P"][i, :k, :n] = np.asarray(mp["P"], dtype=np.float64)
    arr["L"][i, :k, :k] = d[:, None] * ((V * np.sqrt(np.clip(w, 0.0, None))) @ V.T)
    arr["formal_error"][i, :k] = np.asarray(mp["formal_error"], dtype=np.float64)
    arr["dof"][i] = 2.0                 # any dof ≥ 2 keeps the (unused) χ² draws defined


def _put_wls(arr, i, psr, n, k):
    """Row i of the kernel from the pulsar's own linearised WLS fit."""
    M = np.asarray(psr.design_matrix(), dtype=np.float64)
    sigma = np.asarray(psr.toas.error_us, dtype=np.float64) * 1e-6
    try:
        check_degeneracy(M, sigma, psr.fit_names)
    except JaxtimingError as e:
        raise type(e)(f"{psr.name}: {e}") from None
    fac = wls_factor(jnp.asarray(M), jnp.asarray(sigma))
    cov = np.asarray(fac.cov)
    arr["P"][i, :k, :n] = np.asarray(fac.P)
    arr["M"][i, :n, :k] = M
    arr["weights"][i, :n] = np.asarray(fac.weights)
    arr["L"][i, :k, :k] = np.linalg.cholesky(cov)
    arr["formal_error"][i, :k] = np.sqrt(np.diag(cov))
    arr["dof"][i] = n - k


def draw_array_inputs(seed: int, s: int, ia: int, block: int, n_sources: int, dofs, npar: int, out=None):
    """Random inputs of one block of RNG_BLOCK realisations (see module notes): u (B, 4, K)
    uniforms, g (B, 2, K) normals (shared by the array), z_par (B, P, npar) normals and
    z_chi (B, P, 2) (a normal and a χ²(dof_p − 1) draw) per pulsar.  Written into ``out``."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(s, ia, block))))
    dofs = np.asarray(dofs, dtype=float)
    nb, P = RNG_BLOCK, dofs.size
    if out is None:
        out = (np.empty((nb, N_UNIFORM, n_sources)), np.empty((nb, 2, n_sources)), np.empty((nb, P, npar)),
               np.empty((nb, P, 2)))
    u, g, zp, zc = out
    rng.random(out=u)
    rng.standard_normal(out=g)
    rng.standard_normal(out=zp)
    zc[..., 0] = rng.standard_normal((nb, P))
    zc[..., 1] = rng.chisquare(dofs - 1.0, (nb, P))
    return out


def _pulsar_residuals(src, tau, mask, psr_dir, dist, pulsar_term, block=64):
    """Residuals (B, N) [s] of one pulsar for a batch of source sets (B, K): the earth − pulsar
    bracket of every source (:func:`jaxtiming.gwb.planewave.source_bracket`), summed over sources in
    ``lax.scan`` blocks, mean over the real TOAs removed (padding → 0)."""
    cmu, a = reduced_amplitude(src, psr_dir)
    amp, w, psi = source_bracket(cmu, a, src.f, src.phase, dist, pulsar_term)
    R = batched_sinusoid_sum(amp, w, psi, tau, block)
    return demean(R, mask)


def _per_pulsar(kern):
    return (kern.tau, kern.mask, kern.P, kern.M, kern.weights, kern.L, kern.formal_error, kern.dof,
            kern.dirs, kern.dists)


def array_residuals(kern: ArrayKernel, u, g, amplitude, *, band, spectrum, pulsar_term: bool, n_sources: int):
    """Injected GWB residuals (B, P, N) [s] of every pulsar for B shared source sets."""
    src = gwbkgrd_sources(u, g, amplitude, band, spectrum, n_sources)

    def one(xs):
        tau, mask, *_, d, dist = xs
        return _pulsar_residuals(src, tau, mask, d, dist, pulsar_term)

    return jnp.moveaxis(jax.lax.map(one, _per_pulsar(kern)), 0, 1)


def array_batch(kern: ArrayKernel, u, g, z_par, z_chi, amplitude, *, band, spectrum, pulsar_term: bool,
                white: bool, n_sources: int):
    """B realisations of the whole array: inputs as :func:`draw_array_inputs` (B rows) →
    offsets (B, P, npar), scaled formal errors (B, P, npar), χ² (B, P), wrms [µs] (B, P)."""
    src = gwbkgrd_sources(u, g, amplitude, band, spectrum, n_sources)

    def one(xs):
        tau, mask, Pm, M, w, L, fe, dof, d, dist, zp, zc = xs
        R = _pulsar_residuals(src, tau, mask, d, dist, pulsar_term)
        dp = R @ Pm.T
        post = R - dp @ M.T
        chi2 = jnp.sum(post * post * w, -1)
        return white_finish(dp, chi2, zp @ L.T if white else None, zc, fe, dof, jnp.sum(w), white)

    out = jax.lax.map(one, (*_per_pulsar(kern), jnp.moveaxis(z_par, 1, 0), jnp.moveaxis(z_chi, 1, 0)))
    return tuple(jnp.moveaxis(o, 0, 1) for o in out)


def array_tasks(n_spectra: int, n_amplitudes: int, realisations: int, chunk: int, amp_chunk: int = 1):
    """Tasks (s, ia0, ia1, r0, r1): spectrum, amplitude range, realisation range."""
    if chunk < 1 or chunk % RNG_BLOCK:
        raise JaxtimingError(f"chunk must be a positive multiple of {RNG_BLOCK} realisations, got {chunk}")
    if amp_chunk < 1:
        raise JaxtimingError(f"amplitude chunk must be at least 1, got {amp_chunk}")
    return [(s, a0, min(a0 + amp_chunk, n_amplitudes), r0, min(r0 + chunk, realisations))
            for s in range(n_spectra) for a0 in range(0, n_amplitudes, amp_chunk)
            for r0 in range(0, realisations, chunk)]


class _ArrayRunner:
    """Runs tasks of one array sweep on ``ndev`` local devices (the realisation axis sharded)."""

    def __init__(self, kern: ArrayKernel, cfg, spectra, chunk: int, ndev: int = 1):
        devs = jax.local_devices()
        if not 1 <= ndev <= len(devs):
            raise JaxtimingError(f"devices must be between 1 and the {len(devs)} local device(s), got {ndev}")
        self.cfg, self.ndev, self.spectra = cfg, ndev, tuple(spectra)
        # common random numbers on the fast path: a task's amplitudes share one accumulation at
        # A = 1, each finished on the host (see _sweep._SharedAmplitudeRunner)
        self.shared = shares_amplitudes(cfg)
        self.cfgs = [replace(cfg, spectrum=s).resolved() for s in self.spectra]
        self.spec_objs = [as_spectrum(s) for s in self.spectra]
        quantum = INNER_BATCH * ndev
        self.padded = quantum * math.ceil(chunk / quantum)
        self.npar, self.P = kern.npar, kern.n_pulsars
        self.dofs = np.asarray(kern.dof)
        if ndev > 1:
            self.mesh = Mesh(np.asarray(devs[:ndev]), ("r",))
            self.rep, self.shard = NamedSharding(self.mesh, PS()), NamedSharding(self.mesh, PS("r"))
        else:
            self.mesh, self.rep = None, devs[0]
            self.shard = devs[0]
        self.kern = jax.device_put(kern, self.rep)
        if self.shared:         # the host finish's kernel arrays, read back once
            self._host = {"L": np.asarray(kern.L), "fe": np.asarray(kern.formal_error)[None],
                          "dof": np.asarray(kern.dof), "wsum": np.sum(np.asarray(kern.weights), -1)}
        self.bases = {}                             # band → fast-path basis (array_fast)
        if cfg.path == "fast":
            for c in self.cfgs:
                if tuple(c.band) not in self.bases:
                    self.bases[tuple(c.band)] = jax.device_put(build_array_basis(kern, tuple(c.band)), self.rep)
        self._compiled = {}
        self.compile_s = 0.0

    def _program(self, s):
        if s in self._compiled:
            return self._compiled[s]
        c = self.cfgs[s]
        kw = dict(band=tuple(c.band), spectrum=self.spec_objs[s], pulsar_term=c.pulsar_term,
                  white=c.white and not self.shared, n_sources=c.sources)

        basis = self.bases.get(tuple(c.band))

        def body(kern, basis, u, g, zp, zc, amplitude):
            nb = u.shape[0] // INNER_BATCH
            xs = tuple(x.reshape(nb, INNER_BATCH, *x.shape[1:]) for x in (u, g, zp, zc))
            if basis is None:
                fn = lambda a: array_batch(kern, *a, amplitude, **kw)               # noqa: E731
            else:
                fn = lambda a: array_fast_batch(kern, basis, *a, amplitude, **kw)  # noqa: E731
            out = jax.lax.map(fn, xs)
            return tuple(o.reshape(nb * INNER_BATCH, *o.shape[2:]) for o in out)

        if self.mesh is not None:
            body = jax.shard_map(body, mesh=self.mesh, in_specs=(PS(), PS(), PS("r"), PS("r"), PS("r"), PS("r"), PS()),
                                 out_specs=PS("r"), check_vma=False)
        t0 = time.perf_counter()
        shapes = [jax.ShapeDtypeStruct((self.padded, *a.shape[1:]), jnp.float64, sharding=self.shard_spec())
                  for a in self._empty()]
        amp = jax.ShapeDtypeStruct((), jnp.float64, sharding=self.rep_spec())
        prog = jax.jit(body).lower(self.kern, basis, *shapes, amp).compile()
        self.compile_s += time.perf_counter() - t0
        self._compiled[s] = (prog, basis)
        return self._compiled[s]

    def shard_spec(self):
        return self.shard if self.mesh is not None else SingleDeviceSharding(self.shard)

    def rep_spec(self):
        return self.rep if self.mesh is not None else SingleDeviceSharding(self.rep)

    def _empty(self):
        n, K = self.padded + RNG_BLOCK, self.cfg.sources
        return (np.empty((n, N_UNIFORM, K)), np.empty((n, 2, K)), np.empty((n, self.P, self.npar)),
                np.empty((n, self.P, 2)))

    def inputs(self, s, ia, r0, r1):
        arrs = self._empty()
        key_ia = 0 if self.cfg.common_random else ia
        for i, b in enumerate(range(r0 // RNG_BLOCK, -(-r1 // RNG_BLOCK))):
            sl = slice(i * RNG_BLOCK, (i + 1) * RNG_BLOCK)
            draw_array_inputs(self.cfg.seed, s, key_ia, b, self.cfg.sources, self.dofs, self.npar,
                              out=tuple(a[sl] for a in arrs))
        n = r1 - r0
        for a in arrs:                              # rows past the task's last realisation
            a[n:] = 0.0
        arrs[-1][n:, :, 1] = 1.0                    # harmless χ² padding
        return [a[:self.padded] for a in arrs]

    def dispatch(self, task):
        """Start every amplitude of a task (asynchronously): one program run each, or one at
        A = 1 for all of them (``shared``)."""
        s, ia0, ia1, r0, r1 = task
        prog, basis = self._program(s)
        pend = []
        for ia in (ia0,) if self.shared else range(ia0, ia1):
            host = self.inputs(s, ia, r0, r1)
            arrs = [jax.device_put(a, self.shard_spec()) for a in host]
            amp = 1.0 if self.shared else self.cfgs[s].amplitudes[ia]
            pend.append(prog(self.kern, basis, *arrs, jax.device_put(np.float64(amp), self.rep_spec())))
        return task, pend, (host[-2], host[-1]) if self.shared else None

    def collect(self, pending):
        """(task, part): part arrays (P, n_amplitudes, n_realisations, ...)."""
        task, pend, white_draws = pending
        n = task[4] - task[3]
        names = ("offset", "formal_error_scaled", "chi2", "wrms_us")
        if self.shared:
            pend = self._finish_amplitudes(task, pend[0], *white_draws)
        part = {}
        for j, k in enumerate(names):
            stacked = np.stack([np.asarray(res[j])[:n] for res in pend], axis=0)   # (nA, n, P, ...)
            part[k] = np.moveaxis(stacked, 2, 0)                                   # (P, nA, n, ...)
        return task, part

    def _finish_amplitudes(self, task, unit, z_par, z_chi):
        """Every amplitude's outputs from the background at A = 1 (offsets and χ² scale as A
        and A²) and the white-noise draws, on the host (:func:`finish_amplitudes`)."""
        s, ia0, ia1 = task[:3]
        dp1, chi1 = np.asarray(unit[0]), np.asarray(unit[2])
        white, h = self.cfgs[s].white, self._host
        dpw = np.einsum("bpk,pjk->bpj", z_par, h["L"]) if white else None
        return list(finish_amplitudes(self.cfgs[s].amplitudes[ia0:ia1], dp1, chi1, dpw, z_chi, h["fe"], h["dof"],
                                      h["wsum"], white))


def injected_residuals(kern: ArrayKernel, cfg, *, amplitude_index: int = 0, r0: int = 0, r1: int | None = None,
                       spectrum_index: int = 0, spectra=None):
    """The GWB residuals (n, P, N) [s] that :func:`sweep_array` injects in realisations
    [r0, r1) of one amplitude (same random numbers; padding = 0, see ``kern.mask``)."""
    cfg = cfg.resolved() if spectra is None else cfg
    spectra = (cfg.spectrum,) if spectra is None else tuple(spectra)
    r1 = cfg.realisations if r1 is None else r1
    run = _ArrayRunner(kern, cfg, spectra, r1 - r0)
    c = run.cfgs[spectrum_index]
    u, g, _, _ = run.inputs(spectrum_index, amplitude_index, r0, r1)
    kw = dict(band=tuple(c.band), spectrum=run.spec_objs[spectrum_index], pulsar_term=c.pulsar_term,
              n_sources=c.sources)
    fn = jax.jit(lambda k, u, g, a: array_residuals(k, u, g, a, **kw))
    return np.asarray(fn(kern, u, g, c.amplitudes[amplitude_index]))[:r1 - r0]


def inject_array_residuals(pulsars, cfg, *, amplitude_index: int = 0, ref_mjd: float | None = None,
                           default_distance_kpc: float | None = None):
    """The shared GWB of an array, as residuals at every pulsar's own TOAs.

    Realisation r of ``cfg`` (amplitude ``cfg.amplitudes[amplitude_index]``) is the background
    :func:`sweep_array` injects in its realisation r for the same pulsars, seed and options (the
    same random numbers: :func:`draw_array_inputs`, one common time origin ``ref_mjd``), so it is
    Hellings–Downs correlated across the array.  No fit is set up: only the pulsars' TDB times,
    directions and distances enter.

    ``pulsars`` are jaxtiming Pulsars or members without TOAs of their own (a Feather member,
    :func:`_is_member`: its TDB times ``t_mjd``, ``direction`` and ``distance_kpc``).  The pulsar
    term's distance is ``cfg.distance_kpc``, else 1/PX (a Feather member: ``distance_kpc``, the
    file's ``pdist``); a pulsar without a positive one is an error unless
    ``default_distance_kpc`` is given, which it then gets (only the pulsar
    term's phase depends on the distance: for L ≫ c/f the pulsar terms are uncorrelated between
    pulsars and with the earth term whatever L is).

    Returns ``(residuals, info)``: a list of (R, N_p) arrays [s] (mean over each pulsar's TOAs
    removed) in the order of ``pulsars``, and :func:`build_array_kernel`'s ``info``
    (``names``, ``ntoa``, ``ref_mjd``, ...) with ``distance_m`` (per pulsar; 0 without the pulsar
    term) and ``default_distance`` (the names of the pulsars given ``default_distance_kpc``) added.
    """
    pulsars = list(pulsars)
    cfg = replace(cfg, path="direct").resolved()       # the fast path's basis is for fits only
    _check_config(cfg)
    if not 0 <= amplitude_index < len(cfg.amplitudes):
        raise JaxtimingError(f"amplitude_index {amplitude_index} outside the {len(cfg.amplitudes)} amplitude(s)")

    bad = ([p.name for p in pulsars if pulsar_term_distance_kpc(p) is None]
           if cfg.pulsar_term and cfg.distance_kpc is None else [])
    if bad and default_distance_kpc is None:
        raise JaxtimingError(f"{', '.join(bad)}: the pulsar term needs a distance and the par file has no "
                             "positive PX (a Feather file: no positive pdist); give a distance (--distance-kpc) "
                             "or switch the pulsar term off")
    maps = [{"names": ("none",), "P": np.zeros((1, _ntoa(p))), "noise_cov": np.zeros((1, 1)),
             "formal_error": np.zeros(1)} for p in pulsars]
    for p, mp in zip(pulsars, maps):
        if p.name in bad:
            mp["distance_m"] = float(default_distance_kpc) * KPC_M
        elif _is_member(p):
            mp["distance_m"] = (0.0 if not cfg.pulsar_term else float(cfg.distance_kpc or pulsar_term_distance_kpc(p)) * KPC_M)
    kern, info = build_array_kernel(pulsars, cfg, ref_mjd=ref_mjd, maps=maps)
    R = cfg.realisations
    run = _ArrayRunner(kern, cfg, (cfg.spectrum,), min(R, RNG_BLOCK))
    kw = dict(band=tuple(cfg.band), spectrum=run.spec_objs[0], pulsar_term=cfg.pulsar_term, n_sources=cfg.sources)
    fn = jax.jit(lambda k, u, g, a: array_residuals(k, u, g, a, **kw))       # one program for every block
    parts = []
    for r0 in range(0, R, RNG_BLOCK):            # block-aligned ranges: the sweep's random streams
        r1 = min(R, r0 + RNG_BLOCK)
        u, g, _, _ = run.inputs(0, amplitude_index, r0, r1)
        parts.append(np.asarray(fn(run.kern, u, g, cfg.amplitudes[amplitude_index]))[:r1 - r0])
    res = np.concatenate(parts, axis=0)
    info = {**info, "distance_m": tuple(float(d) for d in np.asarray(kern.dists)), "default_distance": tuple(bad)}
    return [res[:, i, :n] for i, n in enumerate(info["ntoa"])], info


class ArrayPartStore(PartStore):
    """:class:`~jaxtiming.montecarlo.PartStore` of an array sweep: one checked ``.npz`` per task
    (spectrum, amplitude range, realisation range)."""

    pattern = "s*_a*_r*.npz"

    def _path(self, task):
        s, a0, a1, r0, r1 = task
        return self.dir / f"s{s:03d}_a{a0:05d}-{a1:05d}_r{r0:07d}_{r1:07d}.npz"


def default_chunk(cfg) -> int:
    """Realisations per task: all of one amplitude up to 500 (a multiple of RNG_BLOCK)."""
    return int(min(500, RNG_BLOCK * math.ceil(cfg.realisations / RNG_BLOCK)))


def _dask_runner(payload):
    """A Dask worker's task runner, from the payload :func:`~jaxtiming.montecarlo._dask.run_dask` scatters."""
    kern = ArrayKernel.from_numpy(payload["kernel"])
    return _ArrayRunner(kern, SweepConfig.from_json(payload["cfg"]), payload["spectra"], payload["chunk"], 1)


def sweep_array(pulsars, cfg, *, spectra=None, chunk: int | None = None, amp_chunk: int = 1, store=None,
                progress=None, devices: int | None = None, dask=None, ref_mjd: float | None = None,
                kernel=None):
    """Run the Monte-Carlo grid for a whole array under one shared background per realisation.

    Parameters
    ----------
    pulsars : sequence of :class:`~jaxtiming.pulsar.Pulsar`
    cfg : :class:`~jaxtiming.montecarlo._sweep.SweepConfig` (plane-wave generator, linear fit; ``cfg.path``
        "fast" (exact Chebyshev expansion, :mod:`jaxtiming.montecarlo._array_fast`) or "direct").
    spectra : sequence of spectrum strings, optional — several spectral models in one run (a
        leading spectrum axis in the results); default ``(cfg.spectrum,)`` and no such axis.
    chunk : realisations per task (multiple of 50; default :func:`default_chunk`);
    amp_chunk : amplitudes per task.
    store : :class:`ArrayPartStore`, optional — completed tasks are saved there and tasks already
        there are loaded (checkpoint/resume).
    progress : callable(done, total), optional.
    devices : local JAX devices to shard the realisation axis over (default: all).
    dask : None, ``"local:N"``, a scheduler address or a ``distributed.Client``
        (:mod:`jaxtiming.montecarlo._dask`); then ``devices`` is ignored (each worker uses one).
    ref_mjd : common time origin (TDB MJD), default: the middle of all TOAs.
    kernel : ``(ArrayKernel, info)`` from :func:`build_array_kernel`, to skip the set-up.

    Returns
    -------
    dict: ``offset``, ``formal_error_scaled`` ([S,] P, A, R, npar_max; NaN on padding),
    ``formal_error`` (P, npar_max), ``chi2``, ``wrms_us`` ([S,] P, A, R), ``pulsars`` (names),
    ``parameters`` (tuple per pulsar), ``amplitudes``, ``spectra``, ``ref_mjd``, ``executor``,
    ``timing``.
    """
    _check_config(cfg)
    t0 = time.perf_counter()
    multi = spectra is not None
    spectra = (cfg.spectrum,) if spectra is None else tuple(spectra)
    if not spectra:
        raise JaxtimingError("spectra: give at least one spectrum")
    for sp in spectra:
        replace(cfg, spectrum=sp).resolved()        # unknown spectra fail here, before any work
    kern, info = kernel if kernel is not None else build_array_kernel(pulsars, cfg, ref_mjd=ref_mjd)
    S, A, R = len(spectra), len(cfg.amplitudes), cfg.realisations
    Pn, K = kern.n_pulsars, kern.npar
    chunk = default_chunk(cfg) if chunk is None else int(chunk)
    shared = shares_amplitudes(cfg)
    if shared:                                      # one accumulation serves a task's amplitudes
        amp_chunk = A
    tasks = array_tasks(S, A, R, chunk, amp_chunk)
    out = {k: np.full((S, Pn, A, R, K), np.nan) for k in ("offset", "formal_error_scaled")}
    out.update({k: np.full((S, Pn, A, R), np.nan) for k in ("chi2", "wrms_us")})
    ledger = TaskLedger(tasks, lambda t, part: _put(out, t, part), store=store, progress=progress, t0=t0)
    todo, finish, setup_s = ledger.todo, ledger.finish, ledger.setup_s

    if dask is not None:
        executor, extra = run_dask(dask, kern, cfg, spectra, chunk, todo, finish, build_runner=_dask_runner)
    else:
        ndev = len(jax.local_devices()) if devices is None else int(devices)
        runner = _ArrayRunner(kern, cfg, spectra, chunk, ndev)
        t_run = time.perf_counter()
        for task, part in pipelined(runner, todo):
            finish(task, part)
        executor = "single" if ndev == 1 else f"sharded:{ndev}"
        extra = {"compile_s": runner.compile_s, "run_s": time.perf_counter() - t_run - runner.compile_s}
    fe = np.asarray(kern.formal_error).copy()
    for i, k in enumerate(info["npar"]):            # padded parameters → NaN
        fe[i, k:] = np.nan
        for key in ("offset", "formal_error_scaled"):
            out[key][:, i, :, :, k:] = np.nan
    if info.get("maps"):                            # not a least-squares fit: see build_array_kernel
        for key in ("formal_error_scaled", "chi2", "wrms_us"):
            out[key][...] = np.nan
    if not multi:
        out = {k: v[0] for k, v in out.items()}
    out.update({"formal_error": fe, "pulsars": info["names"], "parameters": info["parameters"],
                "amplitudes": np.asarray(cfg.amplitudes), "spectra": spectra, "ref_mjd": info["ref_mjd"],
                "executor": executor, "ntoa": info["ntoa"]})
    out["timing"] = {"setup_s": setup_s, "first_task_s": ledger.first_s or 0.0,
                     "total_s": time.perf_counter() - t0, "tasks": len(tasks), "resumed_tasks": len(tasks) - len(todo),
                     "chunk": chunk, "amp_chunk": amp_chunk, "path": cfg.path,
                     "source_passes": len(todo) if shared else sum(t[2] - t[1] for t in todo), **extra}
    return out


def _put(out, task, part):
    s, a0, a1, r0, r1 = task
    for k, v in part.items():
        if k in out:
            out[k][s, :, a0:a1, r0:r1] = v
