"""Read noise models: par-file keys, NANOGrav ``PSR_noise.txt``, enterprise/discovery JSON.

Units of the result (:class:`~jaxtiming.noise.model.NoiseSpec`): EFAC dimensionless, T2EQUAD and
ECORR [µs], TNEQ [log10 s], power laws as (log10 A, γ) at f_yr = 1/yr (enterprise's).

Par keys: ``T2EFAC``/``EFAC``, ``T2EQUAD``/``EQUAD`` [µs], ``TNEF``, ``TNEQ`` [log10 s],
``ECORR``/``TNECORR``/``T2ECORR`` [µs] (``KEY -flag value x``); ``TNRedAmp`` (log10 A),
``TNRedGam`` (γ), ``TNRedC`` (modes); ``TNDMAmp``, ``TNDMGam``, ``TNDMC``; ``RNAMP``/``RNIDX``
(tempo's convention), converted as PINT 1.1.8 does (``PLRedNoise.get_plc_vals``):
A = RNAMP / (86400 · 365.24 · 10⁶ / (2π√3)), γ = −RNIDX.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

from jaxtiming.errors import NoiseError, ParseError
from jaxtiming.noise.model import DEFAULT_NMODES, NoiseSpec, NoiseWarning, PowerLaw, WhiteTerm

__all__ = ["noise_from_par", "noise_from_nanograv", "noise_from_json", "RNAMP_FACTOR"]

#: tempo RNAMP → enterprise A: A = RNAMP / RNAMP_FACTOR (PINT 1.1.8 ``PLRedNoise.get_plc_vals``).
RNAMP_FACTOR = 86400.0 * 365.24 * 1e6 / (2.0 * math.pi * math.sqrt(3.0))

_GP_KEYS = {"TNREDAMP": ("red", "A"), "TNREDGAM": ("red", "g"), "TNREDC": ("red", "n"),
            "TNDMAMP": ("dm", "A"), "TNDMGAM": ("dm", "g"), "TNDMC": ("dm", "n"),
            "RNAMP": ("rn", "A"), "RNIDX": ("rn", "g")}


def _powerlaws(vals, where, nmodes):
    out = {}
    for name, tnkey in (("red", "TNRed"), ("dm", "TNDM")):
        v = vals.get(name, {})
        if not v:
            continue
        if "A" not in v or "g" not in v:
            miss = f"{tnkey}Amp" if "A" not in v else f"{tnkey}Gam"
            raise NoiseError(f"{where}: {tnkey} noise needs both {tnkey}Amp and {tnkey}Gam ({miss} missing)")
        out[name] = PowerLaw(v["A"], v["g"], int(v.get("n", nmodes)), origin=where)
    rn = vals.get("rn", {})
    if rn:
        if "red" in out:
            raise NoiseError(f"{where}: red noise given twice (TNRedAmp and RNAMP)")
        if "A" not in rn or "g" not in rn:
            raise NoiseError(f"{where}: RNAMP needs RNIDX and RNIDX needs RNAMP")
        if not rn["A"] > 0:
            raise NoiseError(f"{where}: RNAMP must be > 0, got {rn['A']}")
        out["red"] = PowerLaw(math.log10(rn["A"] / RNAMP_FACTOR), -rn["g"], nmodes, origin=where)
    return out


def noise_from_par(par, *, nmodes: int = DEFAULT_NMODES) -> NoiseSpec:
    """The noise model of a parsed par file (:class:`~jaxtiming.io.par.ParFile`) or a path.

    ``nmodes``: Fourier modes where the par file has no ``TNRedC``/``TNDMC``.
    """
    from jaxtiming.io.par import ParFile, read_par

    if not isinstance(par, ParFile):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            par = read_par(os.fspath(par))
    path = par.path or "par text"
    white = [WhiteTerm(t.kind, t.flag, t.value, t.x, f"{path}:{t.lineno}") for t in par.noise]
    vals = {}
    for ln in par.unused:
        k = ln.key.upper()
        if k == "T2ECORR":
            tk = ln.raw_tokens
            if len(tk) < 3 or not tk[0].startswith("-"):
                raise ParseError("T2ECORR must be 'T2ECORR -flag value number'", file=path, line=ln.lineno)
            white.append(WhiteTerm("ECORR", tk[0][1:], tk[1], _num(tk[2], ln, path), f"{path}:{ln.lineno}"))
        elif k in _GP_KEYS:
            if not ln.raw_tokens:
                raise ParseError(f"{ln.key} has no value", file=path, line=ln.lineno)
            comp, what = _GP_KEYS[k]
            vals.setdefault(comp, {})[what] = _num(ln.raw_tokens[0], ln, path)
    gp = _powerlaws(vals, path, nmodes)
    return NoiseSpec(white=tuple(white), red=gp.get("red"), dm=gp.get("dm"), source=path)


def _num(tok, ln, path):
    try:
        return float(tok.replace("D", "e").replace("d", "e"))
    except ValueError:
        raise ParseError(f"{ln.key}: cannot read the number {tok!r}", file=path, line=ln.lineno) from None


def noise_from_nanograv(path, *, flag: str = "f", nmodes: int = DEFAULT_NMODES) -> NoiseSpec:
    """A NANOGrav 9-year ``PSR_noise.txt`` (``efac-BE``, ``equad-BE`` [log10 s, T2EQUAD],
    ``jitter_q-BE`` [log10 s, ECORR], ``RN-Amplitude`` [log10 A], ``RN-spectral-index`` [γ]);
    ``BE`` is the value of the TOAs' ``-flag`` (``-f``, receiver_backend)."""
    path = os.fspath(path)
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise ParseError(f"cannot read noise file: {exc.strerror}", file=path) from None
    white, rn = [], {}
    for i, ln in enumerate(lines, 1):
        tok = ln.split()
        if not tok or tok[0].startswith("#"):
            continue
        if len(tok) != 2:
            raise ParseError(f"expected 'key value', got {ln.strip()!r}", file=path, line=i)
        key, v = tok[0], tok[1]
        try:
            x = float(v)
        except ValueError:
            raise ParseError(f"{key}: cannot read the number {v!r}", file=path, line=i) from None
        where = f"{path}:{i}"
        if key.startswith("efac-"):
            white.append(WhiteTerm("T2EFAC", flag, key[5:], x, where))
        elif key.startswith("equad-"):
            white.append(WhiteTerm("T2EQUAD", flag, key[6:], 10.0**x * 1e6, where))
        elif key.startswith("jitter_q-"):
            white.append(WhiteTerm("ECORR", flag, key[9:], 10.0**x * 1e6, where))
        elif key == "RN-Amplitude":
            rn["A"] = x
        elif key == "RN-spectral-index":
            rn["g"] = x
        else:
            raise ParseError(f"unknown noise key {key!r} (efac-, equad-, jitter_q-, RN-Amplitude, "
                             "RN-spectral-index)", file=path, line=i)
    gp = _powerlaws({"red": rn} if rn else {}, path, nmodes)
    return NoiseSpec(white=tuple(white), red=gp.get("red"), source=path)


_JSON_WHITE = (("_efac", "T2EFAC"), ("_log10_t2equad", "T2EQUAD"), ("_log10_tnequad", "TNEQ"),
               ("_log10_ecorr", "ECORR"), ("_log10_equad", "T2EQUAD"))
_JSON_GP = {"red_noise_log10_A": ("red", "A"), "red_noise_gamma": ("red", "g"),
            "dm_gp_log10_A": ("dm", "A"), "dm_gp_gamma": ("dm", "g")}


def noise_from_json(source, psr: str, *, flag: str = "f", nmodes: int = DEFAULT_NMODES,
                    gw: bool = True) -> NoiseSpec:
    """An enterprise/discovery noise dictionary (a dict or a JSON file) for pulsar ``psr``.

    Keys ``{psr}_{backend}_efac``, ``_log10_t2equad`` (and enterprise's older ``_log10_equad``),
    ``_log10_tnequad``, ``_log10_ecorr``, ``{psr}_red_noise_log10_A``/``_gamma``,
    ``{psr}_dm_gp_log10_A``/``_gamma``, and (``gw``) ``gw_log10_A``/``gw_gamma`` (a common
    process; its auto-covariance here).  ``backend`` is the value of the TOAs' ``-flag``.
    Keys of other pulsars are skipped; keys of this pulsar that match no model are listed in
    one :class:`NoiseWarning`.
    """
    where = "noise dictionary"
    if not isinstance(source, dict):
        where = os.fspath(source)
        try:
            source = json.loads(Path(where).read_text())
        except OSError as exc:
            raise ParseError(f"cannot read noise file: {exc.strerror}", file=where) from None
        except json.JSONDecodeError as exc:
            raise ParseError(f"not JSON: {exc.msg}", file=where, line=exc.lineno) from None
    white, vals, unknown = [], {}, []
    pre = psr + "_"
    for key, v in source.items():
        if key in ("gw_log10_A", "gw_gamma"):
            if gw:
                vals.setdefault("gw", {})["A" if key.endswith("A") else "g"] = float(v)
            continue
        if not key.startswith(pre):
            continue
        rest = key[len(pre):]
        if rest in _JSON_GP:
            comp, what = _JSON_GP[rest]
            vals.setdefault(comp, {})[what] = float(v)
            continue
        for suf, kind in _JSON_WHITE:
            if rest.endswith(suf) and len(rest) > len(suf):
                x = float(v)
                if kind in ("T2EQUAD", "ECORR"):
                    x = 10.0**x * 1e6
                white.append(WhiteTerm(kind, flag, rest[: -len(suf)], x, f"{where}[{key!r}]"))
                break
        else:
            unknown.append(key)
    if unknown:
        warnings.warn(f"{where}: {len(unknown)} key(s) for {psr} match no noise model and are not "
                      f"used: {', '.join(unknown)}", NoiseWarning, stacklevel=2)
    gp = {}
    for name, label in (("red", "red_noise"), ("dm", "dm_gp"), ("gw", "gw")):
        v = vals.get(name)
        if not v:
            continue
        if "A" not in v or "g" not in v:
            raise NoiseError(f"{where}: {psr} {label} needs both log10_A and gamma")
        gp[name] = PowerLaw(v["A"], v["g"], nmodes, origin=f"{where}[{label}]")
    return NoiseSpec(white=tuple(white), red=gp.get("red"), dm=gp.get("dm"), gw=gp.get("gw"),
                     source=where)
