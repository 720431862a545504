"""Gravitational-wave-background spectra and band presets.

Every spectrum is a pure JAX function of frequency ``f`` [Hz] returning the characteristic
strain h_c(f) (dimensionless); the one-sided timing-residual PSD follows from it as
P(f) = h_c(f)^2 / (12 pi^2 f^3) [s^2/Hz] (``psd_from_hc``).

The functions are jit/vmap/grad-safe in ``f`` and in the amplitude ``A``; the spectral
shape parameters (alpha, f0, gamma, fc) are ordinary floats and may also be traced.  The
``Spectrum`` dataclass is frozen and hashable, so it can be a static argument under ``jit``.

References
----------
Hobbs et al. 2009, MNRAS 394, 1945 (Tempo2 GWbkgrd, h_c = A (f/f_yr)^alpha);
Sesana, Vecchio & Colacino 2008, MNRAS 390, 192 (SVC08, broken power law);
Ellis, McLaughlin & Verbiest 2012, eqs. 1-2 (power law and broken power law as used there);
enterprise / discovery ``powerlaw`` (red-noise PSD normalisation).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import pathlib
import tomllib

import jax
import jax.numpy as jnp

from jaxtiming.constants import DAY_S, F_YR
from jaxtiming.errors import JaxtimingError

__all__ = ["gw_entries",
    "hc_powerlaw", "broken_powerlaw", "broken_powerlaw_h0", "psd_from_hc", "red_noise_psd",
    "white_noise", "Spectrum", "SpectrumShape", "load_models", "spectrum_from_string", "BANDS",
    "tempo2_default_band", "band_from", "as_spectrum", "load_presets", "gamma_from_alpha",
    "alpha_from_gamma", "powerlaw_gamma",
]

#: Frequency bands of Ellis, McLaughlin & Verbiest (2012) [Hz]: ``normal`` and ``ultralow``.
BANDS = {"normal": (1e-9, 1e-7), "ultralow": (1e-12, 1e-9)}

_MODELS_FILE = "spectra.toml"


def tempo2_default_band(span_s):
    """Tempo2 GWbkgrd default band ``(0.01 / span, 1 / day)`` [Hz] for a data span [s]."""
    span_s = float(span_s)
    if not span_s > 0:
        raise JaxtimingError(f"data span must be positive, got {span_s} s")
    return (0.01 / span_s, 1.0 / DAY_S)


def band_from(band, span_s=None):
    """Resolve a band given as ``(flo, fhi)``, a preset name of ``BANDS``, or ``None``
    (Tempo2 default for ``span_s``).  Returns a tuple of two Python floats [Hz]."""
    if band is None:
        if span_s is None:
            raise JaxtimingError("band=None needs the data span to apply the Tempo2 default")
        return tempo2_default_band(span_s)
    if isinstance(band, str):
        if band not in BANDS:
            raise JaxtimingError(f"unknown band preset {band!r}; known: {sorted(BANDS)}")
        return BANDS[band]
    flo, fhi = (float(b) for b in band)
    if not 0 < flo < fhi:
        raise JaxtimingError(f"band must satisfy 0 < flo < fhi, got ({flo}, {fhi})")
    return (flo, fhi)


def hc_powerlaw(f, A, alpha=-2.0 / 3.0):
    """Power-law characteristic strain h_c(f) = A (f / f_yr)^alpha.

    Parameters
    ----------
    f : array [Hz]; A : amplitude of h_c at f = 1/yr (yr = 365.25 d); alpha : spectral index
    (-2/3 for circular SMBH binaries driven by GW emission).

    References
    ----------
    Hobbs et al. 2009, eq. 9; Ellis et al. 2012, eq. 1.  Safe under jit, vmap, grad.
    """
    return A * (jnp.asarray(f) / F_YR) ** alpha


def broken_powerlaw_h0(A, f0, gamma, alpha=-2.0 / 3.0, fc=1e-8):
    """h0 of the SVC08 broken law fixed by continuity with ``hc_powerlaw(f, A, alpha)`` at ``fc``:
    h0 = A (fc/f_yr)^alpha (fc/f0)^(-alpha) (1 + fc/f0)^(-gamma)."""
    return A * (fc / F_YR) ** alpha * (fc / f0) ** (-alpha) * (1.0 + fc / f0) ** (-gamma)


def broken_powerlaw(f, A, f0, gamma, alpha=-2.0 / 3.0, fc=1e-8):
    """SVC08 broken power law as run by Ellis et al. (2012): simple power law below ``fc``,
    h_c = h0 (f/f0)^alpha (1 + f/f0)^gamma at and above it, h0 from continuity at ``fc``.

    Parameters
    ----------
    f : array [Hz]; A : power-law amplitude at 1/yr; f0 [Hz], gamma : SVC08 break frequency and
    high-frequency index; alpha : low-frequency index; fc : switch-over frequency [Hz].

    References
    ----------
    Sesana, Vecchio & Colacino 2008, eq. 8 / Table 1 form; Ellis et al. 2012, eq. 2 and Sect. 4.4.
    Safe under jit, vmap, grad (the switch is a ``jnp.where``; both branches are finite).
    """
    f = jnp.asarray(f)
    h0 = broken_powerlaw_h0(A, f0, gamma, alpha, fc)
    high = h0 * (f / f0) ** alpha * (1.0 + f / f0) ** gamma
    return jnp.where(f < fc, hc_powerlaw(f, A, alpha), high)


def psd_from_hc(f, hc):
    """One-sided timing-residual PSD P(f) = h_c^2 / (12 pi^2 f^3) [s^2/Hz] (Hobbs et al. 2009,
    eq. 10; Jenet et al. 2006).  Safe under jit, vmap, grad."""
    f = jnp.asarray(f)
    return hc**2 / (12.0 * jnp.pi**2 * f**3)


def red_noise_psd(f, A, gamma):
    """Generic red-noise PSD, enterprise convention: A^2/(12 pi^2) f_yr^(gamma-3) f^(-gamma)
    [s^2/Hz].  The GWB power law is gamma = 3 - 2 alpha (13/3).  Safe under jit, vmap, grad."""
    f = jnp.asarray(f)
    return A**2 / (12.0 * jnp.pi**2) * F_YR ** (gamma - 3.0) * f ** (-gamma)


def white_noise(f, sigma_s, cadence_s):
    """One-sided PSD of white noise of rms ``sigma_s`` [s] sampled every ``cadence_s`` [s]:
    P = 2 sigma^2 cadence [s^2/Hz], flat up to the Nyquist frequency 1/(2 cadence)."""
    return 2.0 * sigma_s**2 * cadence_s * jnp.ones_like(jnp.asarray(f, dtype=float))


@dataclasses.dataclass(frozen=True)
class Spectrum:
    """A GWB spectral shape (frozen, hashable: usable as a static jit argument).

    Attributes
    ----------
    kind : 'powerlaw' | 'broken' | 'red'
        'powerlaw': h_c = A (f/f_yr)^alpha.  'broken': ``broken_powerlaw`` with (f0, gamma, alpha,
        fc).  'red': enterprise red-noise index ``gamma``, h_c = A (f/f_yr)^((3 - gamma)/2).
    alpha, f0, gamma, fc : float
        Shape parameters (f0, fc in Hz).  For 'red', ``gamma`` is the PSD index.
    name, provenance : str
        Model label and where its numbers come from.
    h0 : float or None
        The model's own quoted h0 (information only: the simulation fixes h0 by continuity).
    band : (flo, fhi) or None
        A default band that goes with this spectrum (e.g. the 'ultralow' preset), or None.
    amplitude : float or None
        The amplitude A (h_c at 1/yr) a named preset quotes (e.g. ``ng15``), or None.
    amplitude_interval : (lo, hi) or None
        The credible interval of that amplitude the preset quotes, and ``interval_level`` its
        level (e.g. "90% credible").
    """

    kind: str = "powerlaw"
    alpha: float = -2.0 / 3.0
    f0: float | None = None
    gamma: float | None = None
    fc: float = 1e-8
    name: str = "powerlaw"
    provenance: str = ""
    h0: float | None = None
    band: tuple | None = None
    amplitude: float | None = None
    amplitude_interval: tuple | None = None
    interval_level: str = ""

    def __post_init__(self):
        if self.kind not in ("powerlaw", "broken", "red"):
            raise JaxtimingError(f"unknown spectrum kind {self.kind!r}; use 'powerlaw', 'broken' or 'red'")
        if self.kind == "broken" and (self.f0 is None or self.gamma is None):
            raise JaxtimingError(f"broken power law {self.name!r} needs f0 and gamma")
        if self.kind == "red" and self.gamma is None:
            raise JaxtimingError("red-noise spectrum needs gamma")

    def hc(self, f, A):
        """Characteristic strain h_c(f) for amplitude ``A`` (jit/vmap/grad-safe in f and A)."""
        return _hc(self.kind, f, A, self.alpha, self.f0, self.gamma, self.fc)

    def psd(self, f, A):
        """Residual PSD h_c^2/(12 pi^2 f^3) [s^2/Hz]."""
        return psd_from_hc(f, self.hc(f, A))

    def shape(self) -> SpectrumShape:
        """The spectrum as a pytree whose numbers are leaves (only the kind is static): passed
        as an argument of a jitted function, every spectrum of a kind shares one program."""
        return SpectrumShape(self.kind, self.alpha, self.f0, self.gamma, self.fc)


def gamma_from_alpha(alpha):
    """PSD index γ of the power law h_c ∝ f^α: P ∝ h_c²/f³ ∝ f^(2α−3), so γ = 3 − 2α
    (α = −2/3 ↔ γ = 13/3)."""
    return 3.0 - 2.0 * alpha


def alpha_from_gamma(gamma):
    """Strain index α = (3 − γ)/2 of the PSD power law P ∝ f^−γ (inverse of :func:`gamma_from_alpha`)."""
    return 0.5 * (3.0 - gamma)


def powerlaw_gamma(gamma, *, name=None, provenance="", amplitude=None, amplitude_interval=None, interval_level=""):
    """The power law of PSD index ``gamma`` in enterprise's terms, P(f) = A²/(12π²) f_yr^(γ−3) f^−γ
    (identical to h_c = A (f/f_yr)^α with α = (3 − γ)/2)."""
    g = float(gamma)
    if not math.isfinite(g):
        raise JaxtimingError(f"gamma must be finite, got {gamma}")
    return Spectrum("red", gamma=g, name=name or f"red:{g:g}", provenance=provenance, amplitude=amplitude,
                    amplitude_interval=None if amplitude_interval is None else tuple(map(float, amplitude_interval)),
                    interval_level=interval_level)


def _hc(kind, f, A, alpha, f0, gamma, fc):
    if kind == "powerlaw":
        return hc_powerlaw(f, A, alpha)
    if kind == "broken":
        return broken_powerlaw(f, A, f0, gamma, alpha, fc)
    return hc_powerlaw(f, A, 0.5 * (3.0 - gamma))


@jax.tree_util.register_pytree_node_class
@dataclasses.dataclass(frozen=True)
class SpectrumShape:
    """The numbers of a :class:`Spectrum` as pytree leaves (tracers under jit), its kind static."""

    kind: str
    alpha: object
    f0: object
    gamma: object
    fc: object

    def tree_flatten(self):
        return (self.alpha, self.f0, self.gamma, self.fc), self.kind

    @classmethod
    def tree_unflatten(cls, kind, leaves):
        return cls(kind, *leaves)

    def hc(self, f, A):
        return _hc(self.kind, f, A, self.alpha, self.f0, self.gamma, self.fc)

    def psd(self, f, A):
        return psd_from_hc(f, self.hc(f, A))


def _read_models(path, where):
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise JaxtimingError(f"{where}: not valid TOML: {exc}") from None
    table = doc.get("models", {})
    if not isinstance(table, dict):
        raise JaxtimingError(f"{where}: [models] must be a table of named models")
    out = {}
    for name, entry in table.items():
        missing = [k for k in ("f0", "gamma") if k not in entry]
        if missing:
            raise JaxtimingError(f"{where}: model {name!r} lacks {', '.join(missing)}")
        unknown = set(entry) - {"f0", "gamma", "alpha", "fc", "h0", "provenance", "reference"}
        if unknown:
            raise JaxtimingError(f"{where}: model {name!r} has unknown keys {sorted(unknown)}")
        out[name] = Spectrum(
            kind="broken", alpha=float(entry.get("alpha", -2.0 / 3.0)), f0=float(entry["f0"]),
            gamma=float(entry["gamma"]), fc=float(entry.get("fc", 1e-8)), name=name,
            provenance=str(entry.get("provenance", f"user-supplied ({where})")),
            h0=None if "h0" not in entry else float(entry["h0"]),
        )
    return out


def load_presets():
    """Named power laws of the packaged ``spectra.toml`` (``[powerlaws.NAME]``: ``A`` at 1/yr,
    ``gamma``, ``provenance``, ``reference``) as ``Spectrum`` objects of kind ``red`` carrying
    their amplitude (``Spectrum.amplitude``).  Ships ``ng15``: A = 2.4e-15, γ = 13/3 (NANOGrav
    15-year, Agazie et al. 2023, ApJL 951, L8)."""
    where = f"jaxtiming/data/{_MODELS_FILE}"
    pkg = importlib.resources.files("jaxtiming").joinpath("data", _MODELS_FILE)
    with importlib.resources.as_file(pkg) as p, open(p, "rb") as fh:
        doc = tomllib.load(fh)
    out = {}
    for name, entry in doc.get("powerlaws", {}).items():
        missing = [k for k in ("A", "gamma", "provenance", "reference") if k not in entry]
        if missing:
            raise JaxtimingError(f"{where}: power law {name!r} lacks {', '.join(missing)}")
        interval = entry.get("A_interval")
        if interval is not None and not (len(interval) == 2 and 0 < interval[0] <= entry["A"] <= interval[1]):
            raise JaxtimingError(f"{where}: power law {name!r}: A_interval must be [lo, hi] around A")
        out[name] = powerlaw_gamma(entry["gamma"], name=name, amplitude=float(entry["A"]),
                                   provenance=f"{entry['provenance']} ({entry['reference']})",
                                   amplitude_interval=interval, interval_level=entry.get("A_interval_level", ""))
    return out


def load_models(path=None):
    """Named broken-power-law models: the packaged ``jaxtiming/data/spectra.toml`` plus, when
    ``path`` is given, the models of that user file (same format: ``[models.NAME]`` tables with
    ``f0`` [Hz], ``gamma`` and optional ``alpha``, ``fc``, ``h0``, ``provenance``).

    The package ships ONE model, the fit h0 = 1.93e-15, f0 = 3.72e-8 Hz, gamma = -1.08, "widely
    quoted as SVC08's fiducial fit (source not confirmed)".  The per-model numbers of SVC08
    Table 1 (VHM, KBD, BVRhf, VHMhopk) are not available and are not invented here.

    Returns a dict name -> ``Spectrum``; a user model reusing a packaged name is an error.
    """
    pkg = importlib.resources.files("jaxtiming").joinpath("data", _MODELS_FILE)
    with importlib.resources.as_file(pkg) as p:
        models = _read_models(p, f"jaxtiming/data/{_MODELS_FILE}")
    if path is not None:
        path = pathlib.Path(path)
        if not path.is_file():
            raise JaxtimingError(f"{path}: spectrum model file not found")
        user = _read_models(path, str(path))
        clash = sorted(set(user) & set(models))
        if clash:
            raise JaxtimingError(f"{path}: model names {clash} already defined by the package; rename them")
        models.update(user)
    return models


def spectrum_from_string(text, *, path=None):
    """Parse a spectrum description.

    ``"powerlaw"`` / ``"powerlaw:ALPHA"``; ``"red:GAMMA"``; a named power law of
    :func:`load_presets` (``"ng15"``, carrying its amplitude); ``"broken:NAME"`` (a model of
    ``load_models(path)``); ``"broken:F0,GAMMA[,ALPHA[,FC]]"`` (a broken power law of that
    shape); ``"normal"`` / ``"ultralow"`` (alpha = -2/3 power law carrying the
    paper's band preset as ``Spectrum.band``).  Unknown input raises a ValueError.
    """
    head, _, arg = str(text).strip().partition(":")
    head = head.lower()
    if head == "powerlaw":
        alpha = -2.0 / 3.0 if not arg else _float(arg, text)
        return Spectrum("powerlaw", alpha=alpha, name="powerlaw")
    if head == "red":
        return Spectrum("red", gamma=_float(arg, text), name=f"red:{arg}")
    if not arg and head in (presets := load_presets()):
        return presets[head]
    if head in BANDS and not arg:
        return Spectrum("powerlaw", name=head, band=BANDS[head])
    if head == "broken" and "," in arg:
        vals = [_float(x, text) for x in arg.split(",")]
        if len(vals) not in (2, 3, 4):
            raise JaxtimingError(f"spectrum {text!r}: use broken:F0,GAMMA[,ALPHA[,FC]]")
        f0, gamma = vals[0], vals[1]
        alpha = vals[2] if len(vals) > 2 else -2.0 / 3.0
        fc = vals[3] if len(vals) > 3 else 1e-8
        if not (f0 > 0 and fc > 0):
            raise JaxtimingError(f"spectrum {text!r}: f0 and fc must be positive [Hz]")
        return Spectrum("broken", alpha=alpha, f0=f0, gamma=gamma, fc=fc, name=f"broken:{arg}",
                        provenance="user-specified shape")
    if head == "broken":
        models = load_models(path)
        if arg not in models:
            raise JaxtimingError(f"unknown broken-power-law model {arg!r}; known: {sorted(models)}")
        return models[arg]
    raise JaxtimingError(
        f"cannot parse spectrum {text!r}; use 'powerlaw[:ALPHA]', 'red:GAMMA', 'broken:NAME', 'broken:F0,GAMMA', "
        f"a power-law preset {sorted(load_presets())} or a band preset {sorted(BANDS)}")


def _float(s, text):
    try:
        v = float(s)
    except ValueError:
        raise JaxtimingError(f"cannot parse the number in spectrum {text!r}") from None
    if not math.isfinite(v):
        raise JaxtimingError(f"spectrum {text!r}: numbers must be finite")
    return v


def as_spectrum(spectrum):
    """A ``Spectrum`` from a ``Spectrum`` or a string (see ``spectrum_from_string``)."""
    if isinstance(spectrum, Spectrum):
        return spectrum
    if isinstance(spectrum, str):
        return spectrum_from_string(spectrum)
    raise JaxtimingError(f"expected a Spectrum or a string, got {type(spectrum).__name__}")


def gw_entries(spectrum, amplitude: float) -> dict:
    """``gw_log10_A`` and ``gw_gamma`` of a power-law background (``hc_powerlaw[:ALPHA]``: γ = 3 − 2α,
    13/3 for α = −2/3; ``red:GAMMA``; ``ng15``); ``{}`` for a spectrum that is not a power law
    (``broken:...``), which an enterprise ``hc_powerlaw`` cannot describe."""
    s = as_spectrum(spectrum)
    if s.kind == "powerlaw":
        gamma = 3.0 - 2.0 * float(s.alpha)
    elif s.kind == "red":
        gamma = float(s.gamma)
    else:
        return {}
    return {"gw_log10_A": math.log10(float(amplitude)), "gw_gamma": gamma}
