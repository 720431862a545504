"""Noise specifications (what a par/noise/JSON file says) and noise models (bound to TOAs).

A :class:`NoiseSpec` is read once on the host (:mod:`jaxtiming.noise.readers`); binding it to a
pulsar's TOAs (:func:`build_noise_model`, :func:`noise_model_for`) gives a frozen
:class:`NoiseModel` holding arrays only: white σ per TOA, the ECORR epoch index per TOA and
weight per epoch, and the Fourier basis F with prior Φ (red, DM and common-process blocks).
The covariance it describes is C = N + U J Uᵀ + F Φ Fᵀ.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from jaxtiming.errors import NoiseError
from jaxtiming.model.astrometry import pulsar_direction
from jaxtiming.model.dispersion import barycentric_frequency
from jaxtiming.noise.ecorr import ECORR_DT_S, ecorr_epochs
from jaxtiming.noise.fourier import chromatic_scale, powerlaw_prior, red_noise_basis
from jaxtiming.noise.white import white_arrays

__all__ = ["WhiteTerm", "PowerLaw", "NoiseSpec", "NoiseModel", "NoiseWarning",
           "build_noise_model", "noise_model_for", "WHITE_KINDS", "DEFAULT_NMODES", "stack_dm_rows",
           "with_red_modes"]

#: White-term kinds and the unit of ``x``: T2EFAC, TNEF (-), T2EQUAD [µs], TNEQ [log10 s], ECORR [µs].
WHITE_KINDS = ("T2EFAC", "T2EQUAD", "TNEF", "TNEQ", "ECORR")
#: Fourier modes when the input names none (PINT's ``TNREDC`` default and enterprise's
#: ``red_noise_block`` use 30; enterprise's ``FourierBasisGP`` defaults to 20).
DEFAULT_NMODES = 30


class NoiseWarning(UserWarning):
    """Noise terms that apply to no TOA (listed in one warning)."""


@dataclass(frozen=True)
class WhiteTerm:
    """One white or ECORR term selecting the TOAs whose tim flag ``-flag`` equals ``value``.

    ``x`` is in the unit of its kind (:data:`WHITE_KINDS`); ``origin`` says where it was read
    (``file:line`` or a JSON key) for messages.
    """

    kind: str
    flag: str
    value: str
    x: float
    origin: str

    def __post_init__(self):
        if self.kind not in WHITE_KINDS:
            raise NoiseError(f"{self.origin}: unknown noise kind {self.kind!r} ({', '.join(WHITE_KINDS)})")
        if not np.isfinite(self.x):
            raise NoiseError(f"{self.origin}: {self.kind} -{self.flag} {self.value} is not finite ({self.x})")
        if self.kind in ("T2EFAC", "TNEF") and not self.x > 0:
            raise NoiseError(f"{self.origin}: {self.kind} -{self.flag} {self.value} = {self.x}: EFAC must be > 0")
        if self.kind in ("T2EQUAD", "ECORR") and self.x < 0:
            raise NoiseError(f"{self.origin}: {self.kind} -{self.flag} {self.value} = {self.x}: must be ≥ 0 µs")

    def selects(self, flags, columns: dict | None = None) -> np.ndarray:
        """The TOAs whose flag ``-flag`` is ``value``.  ``columns``: a {flag: (N,) object array of
        the TOAs' values, None where absent} cache shared by the terms of one model (a release's
        noise file names a few flags in dozens of terms)."""
        if columns is None:
            return np.array([f.get(self.flag) == self.value for f in flags], dtype=bool)
        col = columns.get(self.flag)
        if col is None:
            col = columns[self.flag] = np.array([f.get(self.flag) for f in flags], dtype=object)
        return col == self.value


@dataclass(frozen=True)
class PowerLaw:
    """A power-law Fourier-basis process: log10 A, γ (P ∝ f^−γ), ``nmodes`` modes k/T.

    ``index``: the chromatic index of the basis rows' (1400 MHz/ν)^index scaling; ``None`` is
    the block's own (red and gw 0, dm 2, chrom 4).
    """

    log10_A: float
    gamma: float
    nmodes: int = DEFAULT_NMODES
    origin: str = ""
    index: float | None = None

    def __post_init__(self):
        if not (np.isfinite(self.log10_A) and np.isfinite(self.gamma)):
            raise NoiseError(f"{self.origin}: power law log10_A={self.log10_A}, gamma={self.gamma} not finite")
        if int(self.nmodes) != self.nmodes or self.nmodes < 1:
            raise NoiseError(f"{self.origin}: number of Fourier modes must be a positive integer, got {self.nmodes}")
        if self.index is not None and not np.isfinite(self.index):
            raise NoiseError(f"{self.origin}: chromatic index {self.index} is not finite")


@dataclass(frozen=True)
class NoiseSpec:
    """The noise of one pulsar as read: white/ECORR terms, red, DM (ν⁻²), chromatic (``chrom``,
    ν⁻⁴ unless its ``index`` says otherwise) and common (GW) power laws."""

    white: tuple = ()
    red: PowerLaw | None = None
    dm: PowerLaw | None = None
    gw: PowerLaw | None = None
    source: str = ""
    chrom: PowerLaw | None = None

    def replace(self, **kw) -> NoiseSpec:
        return replace(self, **kw)


def with_red_modes(spec: NoiseSpec, nmodes: int | None) -> NoiseSpec:
    """``spec`` with ``nmodes`` Fourier modes (k/T, k = 1…nmodes) for its red noise, whatever the
    input file gave; the DM, chromatic and common-process terms keep theirs.  ``None``, or a spec
    without red noise: ``spec`` unchanged."""
    if nmodes is None or spec.red is None:
        return spec
    return replace(spec, red=replace(spec.red, nmodes=nmodes))


@dataclass(frozen=True)
class NoiseModel:
    """A noise model bound to N TOAs (host arrays; every method returns arrays for JAX).

    Attributes
    ----------
    psr : pulsar name (for messages).
    sigma_raw_s : (N,) tim-file σ [s]; efac, t2equad_s, tnequad_s : (N,) white terms.
    ecorr_epoch : (N,) int, ECORR epoch of each TOA (−1 none); ecorr_s : (n_epoch,) ECORR [s].
    F : (N, k) Fourier basis (all blocks); phi_s2 : (k,) prior variances [s²].
    blocks : ((name, start, stop), …) the column range of each GP (``red``, ``dm``, ``chrom``, ``gw``).
    t_s : (N,) times [s] used for the basis; tspan_s : T [s].
    """

    psr: str
    sigma_raw_s: np.ndarray
    efac: np.ndarray
    t2equad_s: np.ndarray
    tnequad_s: np.ndarray
    ecorr_epoch: np.ndarray
    ecorr_s: np.ndarray
    F: np.ndarray
    phi_s2: np.ndarray
    blocks: tuple = ()
    t_s: np.ndarray = field(default=None, repr=False)
    tspan_s: float = 0.0

    @property
    def ntoa(self) -> int:
        return len(self.sigma_raw_s)

    def sigma_s(self) -> np.ndarray:
        """White σ [s] per TOA (N,)."""
        return np.sqrt(self.efac**2 * (self.sigma_raw_s**2 + self.t2equad_s**2) + self.tnequad_s**2)

    def ecorr(self):
        """(epoch index (N,), −1 none; weights J = ECORR² [s²] (n_epoch,)): U as index arrays."""
        return self.ecorr_epoch, self.ecorr_s**2

    def basis(self, components=None):
        """Fourier basis F (N, k) and prior Φ (k,) [s²], all blocks or those named."""
        if components is None:
            return self.F, self.phi_s2
        cols = np.concatenate([np.arange(a, b) for n, a, b in self.blocks if n in components]
                              or [np.zeros(0, dtype=int)])
        return self.F[:, cols], self.phi_s2[cols]

    def components(self) -> tuple:
        """Names of the components present: ``white``, ``ecorr`` and the GP blocks."""
        return ("white",) + (("ecorr",) if len(self.ecorr_s) else ()) + tuple(b[0] for b in self.blocks)

    def covariance(self, components=None) -> np.ndarray:
        """Dense covariance (N, N) [s²] of all or the named components (small N only: tests)."""
        comps = self.components() if components is None else tuple(components)
        if self.ntoa > 5000:
            raise NoiseError(f"{self.psr}: dense {self.ntoa}×{self.ntoa} covariance refused; use the GLS factor")
        C = np.zeros((self.ntoa, self.ntoa))
        if "white" in comps:
            C += np.diag(self.sigma_s() ** 2)
        if "ecorr" in comps and len(self.ecorr_s):
            e = self.ecorr_epoch
            same = (e[:, None] == e[None, :]) & (e[:, None] >= 0)
            C += np.where(same, (self.ecorr_s**2)[np.maximum(e, 0)][:, None], 0.0)
        gp = [c for c in comps if c not in ("white", "ecorr")]
        if gp:
            F, phi = self.basis(gp)
            C += (F * phi) @ F.T
        return C


def stack_dm_rows(nm: NoiseModel, dm_sigma) -> NoiseModel:
    """The noise model of a wideband pulsar's stacked data [time residuals; DM residuals]: ``nm``'s
    N TOA rows, then N rows of the DM measurements, white with σ = ``dm_sigma`` [pc cm⁻³] (after
    DMEFAC/DMEQUAD), in no ECORR epoch and outside every GP basis (zero rows of F) — PINT's
    ``WidebandTOAFitter`` covariance, block diagonal.  Units are the rows' own (s, then pc cm⁻³);
    every consumer (the GLS factor, :func:`jaxtiming.noise.draw_noise`, the exact prediction) works
    on the stack as on any vector with that covariance."""
    dm = np.asarray(dm_sigma, dtype=np.float64)
    n = nm.ntoa
    if dm.shape != (n,):
        raise NoiseError(f"{nm.psr}: {dm.shape[0] if dm.ndim else 0} DM uncertainties for {n} TOAs")
    if not (np.all(np.isfinite(dm)) and np.all(dm > 0)):
        raise NoiseError(f"{nm.psr}: DM-measurement uncertainties must be positive and finite")
    t = None if nm.t_s is None else np.concatenate([nm.t_s, nm.t_s])
    return replace(nm, sigma_raw_s=np.concatenate([nm.sigma_raw_s, dm]), efac=np.concatenate([nm.efac, np.ones(n)]),
                   t2equad_s=np.concatenate([nm.t2equad_s, np.zeros(n)]),
                   tnequad_s=np.concatenate([nm.tnequad_s, np.zeros(n)]),
                   ecorr_epoch=np.concatenate([nm.ecorr_epoch, np.full(n, -1, dtype=np.asarray(nm.ecorr_epoch).dtype)]),
                   F=np.vstack([nm.F, np.zeros((n, nm.F.shape[1]))]), t_s=t)


#: The chromatic index of each GP block's basis scaling (1400 MHz/ν)^index when its PowerLaw gives none.
_BLOCK_INDEX = {"red": 0.0, "dm": 2.0, "chrom": 4.0, "gw": 0.0}


def _gp_block(name, pl, t, tspan, freq_mhz):
    F, f = red_noise_basis(t, int(pl.nmodes), tspan, xp=np)
    index = _BLOCK_INDEX.get(name, 0.0) if pl.index is None else float(pl.index)
    if index:
        F = F * chromatic_scale(freq_mhz, index=index, xp=np)[:, None]
    return F, powerlaw_prior(f, 1.0 / tspan, pl.log10_A, pl.gamma, xp=np)


def build_noise_model(spec: NoiseSpec, *, t_s, sigma_s, flags, freq_mhz, psr: str = "",
                      tspan_s: float | None = None, strict: bool = False,
                      ecorr_dt_s: float = ECORR_DT_S) -> NoiseModel:
    """Bind ``spec`` to TOAs: times ``t_s`` (N,) [s] (TDB; any origin), raw σ ``sigma_s`` [s],
    tim ``flags`` (tuple of dict), radio frequencies ``freq_mhz`` (N,) [MHz] scaling the DM basis.

    Terms selecting no TOA are listed in one :class:`NoiseWarning` (``strict``: a
    :class:`~jaxtiming.errors.NoiseError`).  T defaults to max(t) − min(t) (PINT, enterprise).
    ``ecorr_dt_s``: the ECORR epoch width [s] (:func:`jaxtiming.noise.ecorr.ecorr_epochs`;
    default enterprise's and PINT's 1 s).
    """
    t = np.asarray(t_s, dtype=np.float64)
    sig = np.asarray(sigma_s, dtype=np.float64)
    n = len(t)
    if not (sig.shape == (n,) and len(flags) == n and np.shape(freq_mhz) == (n,)):
        raise NoiseError(f"{psr}: t_s, sigma_s, flags and freq_mhz must all have {n} entries")
    if np.any(~(sig > 0)):
        raise NoiseError(f"{psr}: TOA uncertainties must be positive ({int(np.sum(~(sig > 0)))} are not)")
    white = [w for w in spec.white if w.kind != "ECORR"]
    ecorr = [w for w in spec.white if w.kind == "ECORR"]
    columns = {}
    wm = [w.selects(flags, columns) for w in white]
    em = [w.selects(flags, columns) for w in ecorr]
    unmatched = [f"{w.kind} -{w.flag} {w.value} ({w.origin})" for w, m in zip(white + ecorr, wm + em)
                 if not m.any()]
    if unmatched:
        msg = (f"{psr}: {len(unmatched)} noise term(s) of {spec.source or 'the noise model'} select no TOA: "
               + "; ".join(unmatched))
        if strict:
            raise NoiseError(msg)
        warnings.warn(msg, NoiseWarning, stacklevel=3)
    efac, q, e = white_arrays(white, wm) if white else (np.ones(n), np.zeros(n), np.zeros(n))
    if not (np.isfinite(ecorr_dt_s) and ecorr_dt_s > 0):
        raise NoiseError(f"{psr}: the ECORR epoch width must be finite and > 0 s, got {ecorr_dt_s!r}")
    epoch, owner = ecorr_epochs(t, em, dt=float(ecorr_dt_s), names=[f"-{w.flag} {w.value}" for w in ecorr])
    ecorr_s = np.array([ecorr[j].x * 1e-6 for j in owner], dtype=np.float64)
    T = float(t.max() - t.min()) if tspan_s is None else float(tspan_s)
    Fs, phis, blocks, col = [], [], [], 0
    for name in ("red", "dm", "chrom", "gw"):
        pl = getattr(spec, name)
        if pl is None:
            continue
        if not T > 0:
            raise NoiseError(f"{psr}: {name} noise needs TOAs spanning a positive time")
        F, phi = _gp_block(name, pl, t, T, np.asarray(freq_mhz, dtype=np.float64))
        Fs.append(F), phis.append(phi)
        blocks.append((name, col, col + F.shape[1]))
        col += F.shape[1]
    F = np.hstack(Fs) if Fs else np.zeros((n, 0))
    phi = np.concatenate(phis) if phis else np.zeros(0)
    return NoiseModel(psr=psr, sigma_raw_s=sig, efac=efac, t2equad_s=q, tnequad_s=e,
                      ecorr_epoch=epoch, ecorr_s=ecorr_s, F=F, phi_s2=phi, blocks=tuple(blocks),
                      t_s=t, tspan_s=T)


def noise_model_for(psr, spec: NoiseSpec, *, strict: bool = False, tspan_s=None,
                    dm_frequency: str = "barycentric", ecorr_dt_s: float = ECORR_DT_S) -> NoiseModel:
    """:func:`build_noise_model` for a :class:`~jaxtiming.pulsar.Pulsar`: its TDB times from
    PEPOCH, the tim file's σ (before any par-file noise), flags, and the radio frequency at
    which the DM basis is scaled: ``"barycentric"`` (Doppler-shifted, as PINT's ``PLDMNoise``
    and our dispersion delay; enterprise's ``psr.freqs`` are these, PINT's
    ``barycentric_radio_freq``) or ``"topocentric"`` (the tim file's); they differ by the Doppler
    factor, |v/c| ≤ 1e-4.  ``ecorr_dt_s``: as :func:`build_noise_model`."""
    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    freq = np.asarray(psr.tim.freq_mhz, dtype=np.float64)
    if dm_frequency == "barycentric":
        n_t = pulsar_direction(psr.params, np.asarray(psr.data["dt_pos_yr"]), xp=np)
        freq = barycentric_frequency(np.asarray(psr.data["freq_mhz"]), np.asarray(psr.data["ssb_obs_vel_c"]), n_t,
                                     xp=np)
    elif dm_frequency != "topocentric":
        raise NoiseError(f"dm_frequency must be 'barycentric' or 'topocentric', got {dm_frequency!r}")
    return build_noise_model(spec, t_s=t, sigma_s=np.asarray(psr.tim.error_us) * 1e-6,
                             flags=psr.tim.flags, freq_mhz=freq, psr=psr.name, tspan_s=tspan_s,
                             strict=strict, ecorr_dt_s=ecorr_dt_s)
