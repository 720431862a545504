"""The noise dictionary of a Feather pulsar (NANOGrav 15-year, EPTA DR2) as a :class:`NoiseSpec`,
and its noise model bound to the file's TOAs without a par file.

Keys (enterprise's convention, ``PSR`` the pulsar's name, ``BE`` a ``backend_flags`` value):

* ``PSR_BE_efac``, ``PSR_BE_log10_t2equad`` [log10 s] (enterprise's older ``_log10_equad``
  too), ``PSR_BE_log10_tnequad`` [log10 s], ``PSR_BE_log10_ecorr`` [log10 s]: white terms and
  ECORR selecting the TOAs whose ``backend_flags`` is ``BE`` (ECORR epochs: enterprise's rule,
  :mod:`jaxtiming.noise.ecorr`: 1 s, ≥ 2 TOAs, per backend).  A ``BE`` that no TOA has is a
  :class:`ParseError`;
* red noise ``PSR_red_noise_log10_A``/``_gamma`` (NANOGrav) or ``PSR_rn_log10_A``/``_gamma``
  (EPTA); DM noise ``PSR_dm_gp_log10_A``/``_gamma`` (basis ∝ (1400 MHz/ν)²); chromatic noise
  ``PSR_chrom_gp_log10_A``/``_gamma`` (ν⁻⁴) or ``PSR_cn_<index>_gp_log10_A``/``_gamma`` (the
  EPTA files' spelling, (1400 MHz/ν)^index); modes k/T, k = 1…n, T the pulsar's span, n from
  ``PSR_red_components``, ``PSR_dm_gp_components``, ``PSR_chrom_components`` (``null``: the
  term is absent), else 30 (:data:`DEFAULT_NMODES`); ``red_modes`` replaces the red noise's count
  (both the dictionary's and the default);
* the EPTA files' bare ``PSR`` key, equal to ``PSR_red_components``, is that mode count again.

Keys read but not modelled — a deterministic term (EPTA's exponential dip ``expd…``: no
covariance), another pulsar's key, a common-process key without ``gw=True``, a mode count of a
term the dictionary does not give — are listed in ONE :class:`NoiseWarning` per file.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.feather import FeatherPulsar
from jaxtiming.noise.ecorr import ECORR_DT_S
from jaxtiming.noise.model import (
    DEFAULT_NMODES,
    NoiseModel,
    NoiseSpec,
    NoiseWarning,
    PowerLaw,
    WhiteTerm,
    build_noise_model,
    with_red_modes,
)
from jaxtiming.noise.readers import EFAC_RANGE, GAMMA_RANGE, LOG10_A_RANGE, LOG10_S_RANGE

__all__ = ["noise_from_feather", "feather_noise_model", "gls_inputs", "BACKEND_FLAG"]

#: The flag name the white terms select on: the file's ``backend_flags`` column.
BACKEND_FLAG = "backend_flags"
_WHITE = (("_efac", "T2EFAC"), ("_log10_t2equad", "T2EQUAD"), ("_log10_tnequad", "TNEQ"),
          ("_log10_ecorr", "ECORR"), ("_log10_equad", "T2EQUAD"))
_GP = {"red_noise_log10_A": ("red", "A"), "red_noise_gamma": ("red", "g"),
       "rn_log10_A": ("red", "A"), "rn_gamma": ("red", "g"),
       "dm_gp_log10_A": ("dm", "A"), "dm_gp_gamma": ("dm", "g"),
       "chrom_gp_log10_A": ("chrom", "A"), "chrom_gp_gamma": ("chrom", "g")}
_CN = re.compile(r"^cn_([0-9]+(?:\.[0-9]*)?)_gp_(log10_A|gamma)$")
_COMPONENTS = {"red_components": "red", "red_noise_components": "red", "dm_gp_components": "dm",
               "chrom_components": "chrom", "chrom_gp_components": "chrom"}
_DETERMINISTIC = re.compile(r"^expd")
_MAX_MODES = 10**6


def _where(fp: FeatherPulsar) -> str:
    return fp.path or f"{fp.name} (Feather pulsar)"


def _number(v, key, file, rng=None):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParseError(f"noisedict[{key!r}]: expected a finite number, got {v!r:.40}", file=file)
    x = float(v)
    if rng is not None and not rng[0] <= x <= rng[1]:
        raise ParseError(f"noisedict[{key!r}] = {x:g} is outside [{rng[0]:g}, {rng[1]:g}]", file=file)
    return x


def _modes(v, key, file):
    if v is None:
        return None
    if (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v)
            or not 1 <= v < _MAX_MODES):
        raise ParseError(f"noisedict[{key!r}]: expected a number of Fourier modes (a positive integer) or null, "
                         f"got {v!r:.40}", file=file)
    return int(v)


def noise_from_feather(fp: FeatherPulsar, *, nmodes: int | None = None, red_modes: int | None = None,
                       gw: bool = False) -> NoiseSpec:
    """The :class:`NoiseSpec` of a Feather pulsar's noise dictionary (module docstring).

    ``nmodes``: Fourier modes of every GP (default: the dictionary's ``*_components``, else
    30); ``red_modes``: those of the red noise alone (over ``nmodes`` and the dictionary's
    ``PSR_red_components``); ``gw``: read ``gw_log10_A``/``gw_gamma`` as a common process (its
    auto-covariance).

    Raises
    ------
    ParseError
        ``"<file>: noisedict['KEY']: …"`` for a value that is not a finite number in range, a
        white/ECORR key whose backend no TOA has, a mode count that is not a positive integer,
        or a log10_A without its gamma (or the reverse).
    """
    file = _where(fp)
    nd = fp.noisedict or {}
    pre = fp.name + "_"
    backends = set(fp.backend_flags.tolist())
    white, vals, comps, unused, bare = [], {}, {}, [], ()
    index = {}
    for key, v in nd.items():
        if key == fp.name:
            bare = (key, _modes(v, key, file))
            continue
        if key in ("gw_log10_A", "gw_gamma"):
            if gw:
                what = "A" if key.endswith("_A") else "g"
                vals.setdefault("gw", {})[what] = (key, _number(v, key, file, LOG10_A_RANGE if what == "A"
                                                                else GAMMA_RANGE))
            else:
                unused.append(f"{key} (a common process: gw=False)")
            continue
        if not key.startswith(pre):
            unused.append(f"{key} (not {fp.name}'s)")
            continue
        rest = key[len(pre):]
        gp = _GP.get(rest)
        m = _CN.match(rest)
        if m:
            gp = ("chrom", "A" if m.group(2) == "log10_A" else "g")
            index[key] = float(m.group(1))
        if gp:
            comp, what = gp
            rng = LOG10_A_RANGE if what == "A" else GAMMA_RANGE
            if what in vals.get(comp, {}):
                raise ParseError(f"noisedict[{key!r}]: {comp} noise given twice (also {vals[comp][what][0]!r})",
                                 file=file)
            vals.setdefault(comp, {})[what] = (key, _number(v, key, file, rng))
            continue
        if rest in _COMPONENTS:
            comps[_COMPONENTS[rest]] = (key, _modes(v, key, file))
            continue
        for suf, kind in _WHITE:
            if rest.endswith(suf) and len(rest) > len(suf):
                be = rest[: -len(suf)]
                x = _number(v, key, file, EFAC_RANGE if kind == "T2EFAC" else LOG10_S_RANGE)
                if be not in backends:
                    shown = ", ".join(sorted(backends)[:8]) + (", …" if len(backends) > 8 else "")
                    raise ParseError(f"noisedict[{key!r}]: backend {be!r} has no TOA (backend_flags: {shown})",
                                     file=file)
                if kind in ("T2EQUAD", "ECORR"):
                    x = 10.0**x * 1e6                                    # log10 s → µs
                white.append(WhiteTerm(kind, BACKEND_FLAG, be, x, f"{file}[{key!r}]"))
                break
        else:
            why = "deterministic exponential dip: no covariance" if _DETERMINISTIC.match(rest) else "no model"
            unused.append(f"{key} ({why})")
    red_n = comps.get("red", (None, None))[1]
    if bare and bare[1] != red_n:
        unused.append(f"{bare[0]} = {bare[1]} (not {fp.name}_red_components = {red_n})")
    gps, rising = {}, []
    for comp in ("red", "dm", "chrom", "gw"):
        v = vals.get(comp)
        ckey, n = comps.get(comp, (None, None))
        if not v:
            if n is not None:
                unused.append(f"{ckey} = {n} (modes of a term the dictionary does not give)")
            continue
        if "A" not in v or "g" not in v:
            have = next(iter(v.values()))[0]
            raise ParseError(f"noisedict[{have!r}]: {comp} noise needs both log10_A and gamma", file=file)
        ka, kg = v["A"][0], v["g"][0]
        ia, ig = index.get(ka), index.get(kg)
        if ia != ig:
            raise ParseError(f"noisedict[{ka!r}] and [{kg!r}]: chromatic indices differ", file=file)
        modes = nmodes if nmodes is not None else (n if n is not None else DEFAULT_NMODES)
        gps[comp] = PowerLaw(v["A"][1], v["g"][1], int(modes), origin=f"{file}[{ka!r}]", index=ia)
        if v["g"][1] < 0:
            rising.append(f"{kg} = {v['g'][1]:.6g}")
    if rising:
        # enterprise's gamma of a red spectrum is positive; PINT's RNIDX (the spectral index,
        # −gamma) is negative, and a dictionary filled from it carries that sign
        warnings.warn(f"{file}: {'; '.join(rising)} < 0: a power law that rises with frequency, used as given "
                      "(enterprise's gamma of a red spectrum is > 0; PINT's RNIDX, −gamma, is < 0)",
                      NoiseWarning, stacklevel=2)
    if unused:
        warnings.warn(f"{file}: {len(unused)} noise key(s) of {fp.name} not modelled, not used: "
                      + "; ".join(unused), NoiseWarning, stacklevel=2)
    spec = NoiseSpec(white=tuple(white), red=gps.get("red"), dm=gps.get("dm"), chrom=gps.get("chrom"),
                     gw=gps.get("gw"), source=file)
    return with_red_modes(spec, red_modes)


def feather_noise_model(fp: FeatherPulsar, spec: NoiseSpec | None = None, *, strict: bool = False,
                        tspan_s: float | None = None, ecorr_dt_s: float = ECORR_DT_S, **kw) -> NoiseModel:
    """:func:`build_noise_model` on the file's TDB times ``toas``, raw ``toaerrs``, ``backend_flags``
    and ``freqs`` (enterprise's ``psr.freqs``, the barycentric radio frequency, which discovery
    writes; the DM basis scales as (1400 MHz/ν)² at it); ``spec`` defaults to
    :func:`noise_from_feather` (``kw`` passed to it: ``nmodes``, ``red_modes``, ``gw``).  T
    defaults to the pulsar's span; ``ecorr_dt_s`` the ECORR epoch width [s] (default 1 s)."""
    if spec is None:
        spec = noise_from_feather(fp, **kw)
    flags = tuple({BACKEND_FLAG: b} for b in fp.backend_flags.tolist())
    return build_noise_model(spec, t_s=fp.toas_s, sigma_s=fp.toaerrs_s, flags=flags, freq_mhz=fp.freqs_mhz,
                             psr=fp.name, tspan_s=tspan_s, strict=strict, ecorr_dt_s=ecorr_dt_s)


def gls_inputs(fp: FeatherPulsar, model: NoiseModel | None = None) -> tuple:
    """The arguments of :func:`jaxtiming.fit.gls_factor` for a Feather pulsar: ``(M, sigma_s,
    ecorr_epoch, ecorr_weight_s2, F, phi_s2)`` — the file's design matrix and the noise model's
    white σ, ECORR epochs and weights, GP basis and prior (all blocks)."""
    model = feather_noise_model(fp) if model is None else model
    ep, J = model.ecorr()
    F, phi = model.basis()
    return (np.asarray(fp.Mmat, dtype=np.float64), model.sigma_s(), ep, J, F, phi)
