"""Frozen, hashable configuration of a GW-background simulation (static under ``jit``).

``GWBConfig`` gathers every static choice of the two generators; ``GWBConfig.from_dict`` /
``from_toml`` read it from a ``[gwb]`` TOML table, e.g.::

    [gwb]
    generator = "planewave"        # or "fourier"
    spectrum = "broken:svc08"      # see jaxtiming.gwb.spectra.spectrum_from_string
    band = "normal"                # [flo, fhi] in Hz, a preset name, or omitted (Tempo2 default)
    n_sources = 1000
    pulsar_term = true

``simulate_gwb`` dispatches to ``planewave`` / ``fourier`` with it; it is jit/vmap-safe in
``key`` and ``amplitude`` when the TOAs are closed over.
"""

from __future__ import annotations

import dataclasses
import tomllib

import jax
import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb import fourier, planewave
from jaxtiming.gwb.orf import ORFS
from jaxtiming.gwb.spectra import Spectrum, as_spectrum, band_from, spectrum_from_string

__all__ = ["GWBConfig", "simulate_gwb"]


@dataclasses.dataclass(frozen=True)
class GWBConfig:
    """Static GWB settings.

    Attributes
    ----------
    generator : 'planewave' (Tempo2 GWbkgrd) | 'fourier' (Gaussian).
    spectrum : ``Spectrum`` (a string is parsed by ``spectrum_from_string``).
    band : (flo, fhi) [Hz], a ``BANDS`` name, or None: the spectrum's band, else Tempo2's
        default (0.01/span, 1/day).
    n_sources, spacing, method, block, tol : plane-wave options (``planewave.simulate_planewave``).
    n_freqs, sampling, orf : Fourier options (``fourier.simulate_fourier``); ``orf`` also
        documents the plane-wave array, whose correlation is HD by construction.
    pulsar_term : include the pulsar term (plane wave) / unit auto-correlation (Fourier).
    """

    generator: str = "planewave"
    spectrum: Spectrum = Spectrum()
    band: tuple | str | None = None
    n_sources: int = 1000
    spacing: str = "log"
    pulsar_term: bool = True
    method: str = "direct"
    block: int | None = None
    tol: float = 1e-13
    n_freqs: int = 200
    sampling: str = "fixed"
    orf: str = "hd"

    def __post_init__(self):
        if self.generator not in ("planewave", "fourier"):
            raise JaxtimingError(f"generator must be 'planewave' or 'fourier', got {self.generator!r}")
        if isinstance(self.spectrum, str):
            object.__setattr__(self, "spectrum", spectrum_from_string(self.spectrum))
        as_spectrum(self.spectrum)
        if self.band is not None and not isinstance(self.band, str):
            object.__setattr__(self, "band", band_from(self.band))
        elif isinstance(self.band, str):
            band_from(self.band)
        checks = [("spacing", ("log", "linear")), ("method", planewave.METHODS),
                  ("sampling", ("fixed", "random")), ("orf", ORFS)]
        for name, allowed in checks:
            if getattr(self, name) not in allowed:
                raise JaxtimingError(f"{name} must be one of {list(allowed)}, got {getattr(self, name)!r}")
        for name in ("n_sources", "n_freqs", "block"):
            if getattr(self, name) is not None and int(getattr(self, name)) < 1:
                raise JaxtimingError(f"{name} must be >= 1, got {getattr(self, name)}")

    def resolve_band(self, span_s=None):
        """(flo, fhi) [Hz]: the configured band, the spectrum's band, or Tempo2's default."""
        band = self.band if self.band is not None else self.spectrum.band
        return band_from(band, span_s)

    @classmethod
    def from_dict(cls, d, *, models_path=None):
        """Build from a mapping (a TOML ``[gwb]`` table); ``spectrum`` may be a string, parsed
        with the models of ``models_path`` (or ``d['models']``) added to the packaged ones."""
        d = dict(d)
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)} - {"models"}
        if unknown:
            raise JaxtimingError(f"unknown [gwb] keys {sorted(unknown)}")
        path = d.pop("models", models_path)
        if isinstance(d.get("spectrum"), str):
            d["spectrum"] = spectrum_from_string(d["spectrum"], path=path)
        if isinstance(d.get("band"), list):
            d["band"] = tuple(d["band"])
        return cls(**d)

    @classmethod
    def from_toml(cls, path, table="gwb"):
        """Read the ``[table]`` of a TOML file."""
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
        if table not in doc:
            raise JaxtimingError(f"{path}: no [{table}] table")
        return cls.from_dict(doc[table])


def simulate_gwb(key, t_s, psr_dirs, psr_dists_m, amplitude, *, config=GWBConfig()):
    """Residuals [s], (N,) for one pulsar or (P, N) for an array sharing one background.

    ``t_s`` from one common epoch; ``psr_dirs`` (3,)/(P, 3); ``psr_dists_m`` scalar/(P,) (unused
    by the Fourier generator).  jit/vmap-safe in key and amplitude (close over t_s).
    """
    c = config
    try:
        span = float(np.ptp(np.asarray(t_s, dtype=float)))
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        span = None                                     # traced TOAs: the band must be given
    band = c.resolve_band(span)
    if c.generator == "fourier":
        return fourier.simulate_fourier(key, t_s, psr_dirs, c.spectrum, amplitude, band=band,
                                        n_freqs=c.n_freqs, orf=c.orf, pulsar_term=c.pulsar_term,
                                        sampling=c.sampling)
    kw = dict(pulsar_term=c.pulsar_term, method=c.method, block=c.block, tol=c.tol)
    if np.ndim(t_s) == 1:
        return planewave.simulate_planewave(key, t_s, psr_dirs, psr_dists_m, c.spectrum, amplitude,
                                            band=band, n_sources=c.n_sources, spacing=c.spacing, **kw)
    src = planewave.draw_sources(key, c.n_sources, band, c.spectrum, amplitude, spacing=c.spacing)
    return planewave.planewave_residuals_array(src, t_s, psr_dirs, psr_dists_m, fmax=band[1], **kw)
