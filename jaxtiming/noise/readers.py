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
from jaxtiming.io.par import ParFile, check_characters, parse_float, read_par, text_lines, tokens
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
    """The par reader's numbers (:func:`jaxtiming.io.par.parse_float`: no nan/inf/overflow);
    a mode count (``TNRedC``, ``TNDMC``) a positive integer below 10**6."""
    x = parse_float(tok, ln.key, path, ln.lineno)
    if ln.key.upper() in ("TNREDC", "TNDMC") and not (x == int(x) and 1 <= x < 10**6):
        raise ParseError(f"{ln.key} must be a positive integer (a number of Fourier modes), not {tok!r:.40}",
                         file=path, line=ln.lineno)
    return x


#: Ranges a noise-file value must lie in.  The standard priors (enterprise_extensions
#: ``blocks.white_noise_block``: EFAC U(0.01, 10), log10 EQUAD/ECORR [s] U(−8.5, −5);
#: ``red_noise_block``: log10 A U(−20, −11), γ U(0, 7)) lie well inside.  EFAC: 10× below and
#: 100× above the prior; log10 s: from 10**−300 (still a normal float64, zero in effect) to 1 s
#: (beyond any timing noise); log10 A and γ: ten decades / 13 beyond the prior.  Narrow enough
#: that no later step overflows float64 (EFAC·√(σ² + EQUAD²), 10**x, A² f^−γ): a value outside
#: is a damaged file, refused.
EFAC_RANGE = (1e-3, 1e3)
LOG10_S_RANGE = (-300.0, 0.0)        # log10 EQUAD, ECORR, TNEQ [s]: at most 1 s
LOG10_A_RANGE = (-30.0, -5.0)
GAMMA_RANGE = (-20.0, 20.0)
MAX_SHOWN = 60                       # characters of a bad line quoted in a message


def _short(s: str) -> str:
    return s if len(s) <= MAX_SHOWN else s[: MAX_SHOWN - 3] + "..."


def _nanograv_number(tok, key, path, line):
    try:
        return parse_float(tok, "its value", path, line)
    except ParseError as e:      # the key first: "file:line: key: why"
        raise ParseError(f"{_short(key)}: {e.reason}", file=path, line=line) from None


def _in_range(x: float, rng, what: str, file, line=None):
    lo, hi = rng
    if not lo <= x <= hi:
        raise ParseError(f"{what} = {x:g} is outside [{lo:g}, {hi:g}]", file=file, line=line)
    return x


_NANOGRAV_WHITE = (("efac-", "T2EFAC", EFAC_RANGE), ("equad-", "T2EQUAD", LOG10_S_RANGE),
                   ("jitter_q-", "ECORR", LOG10_S_RANGE))
_NANOGRAV_RED = {"RN-Amplitude": ("A", LOG10_A_RANGE), "RN-spectral-index": ("g", GAMMA_RANGE)}


def noise_from_nanograv(path, *, flag: str = "f", nmodes: int = DEFAULT_NMODES) -> NoiseSpec:
    """A NANOGrav 9-year ``PSR_noise.txt`` (``efac-BE``, ``equad-BE`` [log10 s, T2EQUAD],
    ``jitter_q-BE`` [log10 s, ECORR], ``RN-Amplitude`` [log10 A], ``RN-spectral-index`` [γ]);
    ``BE`` is the value of the TOAs' ``-flag`` (``-f``, receiver_backend).

    Lines as the par reader splits them (``\\n`` only; tokens at C whitespace), numbers as it
    reads them (:func:`jaxtiming.io.par.parse_float`: no nan/inf/overflow); every value within
    its range (:data:`EFAC_RANGE`, :data:`LOG10_S_RANGE`, :data:`LOG10_A_RANGE`,
    :data:`GAMMA_RANGE`); a key given twice, a key without a backend, or one of the two red-noise
    lines without the other is a :class:`ParseError` (``file:line``).
    """
    path = os.fspath(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ParseError(f"cannot read noise file: {exc.strerror or exc}", file=path) from None
    white, rn, seen = [], {}, {}
    for i, ln in enumerate(text_lines(data.decode("utf-8", errors="replace")), 1):
        tok = tokens(ln)
        if not tok or tok[0].startswith("#"):
            continue
        check_characters(ln, file=path, lineno=i)
        if len(tok) != 2:
            raise ParseError(f"expected 'key value', got {_short(' '.join(tok))!r}", file=path, line=i)
        key, v = tok
        if key in seen:
            raise ParseError(f"{_short(key)} given twice (first on line {seen[key]})", file=path, line=i)
        seen[key] = i
        where = f"{path}:{i}"
        for pre, kind, rng in _NANOGRAV_WHITE:
            if key.startswith(pre):
                if len(key) == len(pre):
                    raise ParseError(f"{key} names no backend ({pre}BACKEND)", file=path, line=i)
                x = _in_range(_nanograv_number(v, key, path, i), rng, _short(key), path, i)
                white.append(WhiteTerm(kind, flag, key[len(pre):], x if kind == "T2EFAC" else 10.0**x * 1e6,
                                       where))
                break
        else:
            if key not in _NANOGRAV_RED:
                raise ParseError(f"unknown key {_short(key)!r} (expected efac-, equad-, jitter_q-, RN-Amplitude, "
                                 "RN-spectral-index)", file=path, line=i)
            what, rng = _NANOGRAV_RED[key]
            rn[what] = _in_range(_nanograv_number(v, key, path, i), rng, key, path, i)
    if len(rn) == 1:
        have, need = ("RN-Amplitude", "RN-spectral-index") if "A" in rn else ("RN-spectral-index", "RN-Amplitude")
        raise ParseError(f"{have} without {need}", file=path, line=seen[have])
    red = PowerLaw(rn["A"], rn["g"], nmodes, origin=path) if rn else None
    return NoiseSpec(white=tuple(white), red=red, source=path)


_JSON_WHITE = (("_efac", "T2EFAC"), ("_log10_t2equad", "T2EQUAD"), ("_log10_tnequad", "TNEQ"),
               ("_log10_ecorr", "ECORR"), ("_log10_equad", "T2EQUAD"))
_JSON_GP = {"red_noise_log10_A": ("red", "A"), "red_noise_gamma": ("red", "g"),
            "dm_gp_log10_A": ("dm", "A"), "dm_gp_gamma": ("dm", "g")}


class _JsonNumber(str):
    """A JSON number kept as its text, read (with its key in any message) by ``parse_float``."""


def _json_object(pairs):
    seen = set()
    for k, _ in pairs:
        if k in seen:
            raise _JsonDuplicate(k)
        seen.add(k)
    return dict(pairs)


class _JsonDuplicate(Exception):
    pass


def _json_constant(c):
    raise _JsonBadConstant(c)


class _JsonBadConstant(Exception):
    pass


def _json_value(v, key, ctx, file):
    """A float from a JSON value (its text: no nan/inf/overflow) or a dict's int/float;
    ``ctx`` prefixes the key in messages ("" for a file, which ParseError names)."""
    where = f"{ctx}[{_short(repr(key))}]"
    if isinstance(v, _JsonNumber):
        return parse_float(str(v), where, file)
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        x = float(v) if not isinstance(v, int) or abs(v) < 10**308 else math.inf
        if math.isfinite(x):
            return x
        raise ParseError(f"{where}: {x} is not finite", file=file)
    raise ParseError(f"{where}: expected a number, got {type(v).__name__}", file=file)


def _read_json(where):
    try:
        data = Path(where).read_bytes()
    except OSError as exc:
        raise ParseError(f"cannot read noise file: {exc.strerror or exc}", file=where) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 (byte {exc.start})", file=where,
                         line=data[:exc.start].count(b"\n") + 1) from None
    try:
        return json.loads(text, object_pairs_hook=_json_object, parse_constant=_json_constant,
                          parse_float=_JsonNumber, parse_int=_JsonNumber)
    except json.JSONDecodeError as exc:
        raise ParseError(f"not JSON: {exc.msg}", file=where, line=exc.lineno) from None
    except _JsonDuplicate as exc:
        raise ParseError(f"key {_short(repr(exc.args[0]))} given twice", file=where) from None
    except _JsonBadConstant as exc:
        raise ParseError(f"{exc.args[0]} is not a number (JSON has no NaN/Infinity)", file=where) from None
    except RecursionError:
        raise ParseError("not JSON: nested too deeply", file=where) from None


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
    where, file, ctx = "noise dictionary", None, "noise dictionary"
    if not isinstance(source, dict):
        where = file = os.fspath(source)
        ctx = ""
        source = _read_json(where)
        if not isinstance(source, dict):
            raise ParseError(f"expected a JSON object of 'key: value', not a {type(source).__name__}", file=file)
    white, vals, unknown = [], {}, []
    pre = psr + "_"
    for key, v in source.items():
        if not isinstance(key, str):
            raise ParseError(f"{ctx or 'JSON'}: key {_short(repr(key))} is not a string", file=file)
        if key in ("gw_log10_A", "gw_gamma"):
            if gw:
                x = _json_value(v, key, ctx, file)
                pl = "A" if key.endswith("A") else "g"
                rng = LOG10_A_RANGE if pl == "A" else GAMMA_RANGE
                vals.setdefault("gw", {})[pl] = _in_range(x, rng, f"{ctx}[{key!r}]", file)
            continue
        if not key.startswith(pre):
            continue
        rest = key[len(pre):]
        label = f"{ctx}[{_short(repr(key))}]"
        if rest in _JSON_GP:
            comp, what = _JSON_GP[rest]
            rng = LOG10_A_RANGE if what == "A" else GAMMA_RANGE
            vals.setdefault(comp, {})[what] = _in_range(_json_value(v, key, ctx, file), rng, label, file)
            continue
        for suf, kind in _JSON_WHITE:
            if rest.endswith(suf) and len(rest) > len(suf):
                rng = EFAC_RANGE if kind == "T2EFAC" else LOG10_S_RANGE
                x = _in_range(_json_value(v, key, ctx, file), rng, label, file)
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
            raise ParseError(f"{ctx + ': ' if ctx else ''}{psr} {label} needs both log10_A and gamma", file=file)
        gp[name] = PowerLaw(v["A"], v["g"], nmodes, origin=f"{where}[{label}]")
    return NoiseSpec(white=tuple(white), red=gp.get("red"), dm=gp.get("dm"), gw=gp.get("gw"),
                     source=where)


def read_noise_file(path) -> dict:
    """The noise lines of a NANOGrav release ``PSR_noise.txt``.

    The file is read by :func:`jaxtiming.noise.noise_from_nanograv` (one reader of the format:
    its number, range, duplicate-key and character checks) and returned as plain dicts.

    Returns
    -------
    dict with ``efac`` {backend: EFAC}, ``equad_s`` {backend: EQUAD [s]} (the file holds
    log10 seconds), ``ecorr_s`` {backend: ECORR [s]} (``jitter_q-``, log10 s), ``red``
    {``log10_A``, ``gamma``} when present.  ``<backend>`` is the TOA's ``-f`` flag value.

    Raises
    ------
    ParseError
        ``file:line`` for a line that is not ``key value`` with a number in range, an unknown
        key, a key given twice, or one red-noise line without the other.
    """
    spec = noise_from_nanograv(path)
    out = {"efac": {}, "equad_s": {}, "ecorr_s": {}, "red": {}}
    slot = {"T2EFAC": ("efac", 1.0), "T2EQUAD": ("equad_s", 1e-6), "ECORR": ("ecorr_s", 1e-6)}  # µs → s
    for w in spec.white:
        name, scale = slot[w.kind]
        out[name][w.value] = w.x * scale
    if spec.red is not None:
        out["red"] = {"log10_A": spec.red.log10_A, "gamma": spec.red.gamma}
    return out
