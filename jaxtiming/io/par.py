"""tempo2 ``.par`` files: read (text → :class:`ParLine` list → :class:`ParFile`) and write.

The unit table of the package: :attr:`ParFile.params` are in par-file (tempo2) units except
RAJ → hours and DECJ → degrees (parsed exactly from the sexagesimal string, rounded once to
float64), PBDOT/XDOT/EPS1DOT/EPS2DOT with tempo2's rule ``|value| > 1e-7`` → units of 1e-12, and JUMPs in
seconds.  Uncertainties use the same units (the file's RAJ/DECJ errors, seconds of time and
arcsec, are converted).  Epochs are also kept exactly as ``(int, frac)``.  Aliases are
normalised: ``E``→ECC, ``A1DOT``→XDOT, ``LAMBDA``/``BETA``/``PMLAMBDA``/``PMBETA``→ELONG/ELAT/
PMELONG/PMELAT, ``STIGMA``/``VARSIGMA``→STIG, ``TZRFREQ``→TZRFRQ, ``RA``/``DEC``→RAJ/DECJ, ``SOLARN0``/``NE1AU``→NE_SW,
``CLOCK``→CLK, ``PSRJ``/``PSRB``→PSR.

Columns follow tempo2's ``readValue``: after the value a token that is exactly ``0``, ``1`` or
``2`` is a fit flag (2, tempo2's "global" flag, counts as fitted), anything else an
uncertainty; ``KEY value flag unc`` is the four-column form.  :attr:`ParFile.fit` holds only
fittable parameters; every raw flag is in :attr:`ParFile.flags` (tempo2 uses ``START``/
``FINISH`` flag 1 to filter TOAs).
"""

from __future__ import annotations

import dataclasses
import decimal
import math
import os
import re
import unicodedata
import warnings
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.observatory import get_site

__all__ = ["ParLine", "Jump", "DmJump", "ParFile", "read_par", "parse_par", "parse_par_lines",
           "interpret_par", "write_par", "convert_tcb_to_tdb", "canonical_key", "parse_number",
           "split_mjd", "format_mjd", "UnusedParameterWarning", "TCBConversionWarning",
           "NUMERIC_KEYS", "EPOCH_KEYS", "SETTING_KEYS", "IFTE_K", "IFTE_MJD0", "NoiseTerm",
           "DmOffset", "is_numeric_key", "NOISE_KEYS", "DM_NOISE_KEYS", "parse_float", "text_lines", "tokens",
           "check_characters", "MAX_NUMBER_CHARS", "MJD_LIMIT", "NOISE_MODEL_KEYS", "IGNORED_SETTINGS",
           "format_exact"]

IFTE_MJD0 = Fraction("43144.0003725")  # Irwin & Fukushima (1999), as tempo2 and PINT use
IFTE_KM1 = 1.55051979176e-8
IFTE_K = 1.0 + IFTE_KM1
EPOCH_KEYS = ("PEPOCH", "POSEPOCH", "DMEPOCH", "T0", "TASC", "TZRMJD", "START", "FINISH")
NUMERIC_KEYS = frozenset(EPOCH_KEYS) | frozenset(
    "RAJ DECJ ELONG ELAT PMRA PMDEC PMELONG PMELAT PX F0 F1 F2 F3 DM DM1 DM2 PB PBDOT A1 XDOT "
    "OM OMDOT ECC EDOT M2 SINI KIN KOM GAMMA EPS1 EPS2 EPS1DOT EPS2DOT H3 H4 STIG NHARMS "
    "TZRFRQ NE_SW".split())
SETTING_KEYS = frozenset("PSR BINARY EPHEM CLK UNITS TZRSITE NTOA MODE TRES CHI2R NITS "
                         "DILATEFREQ TIMEEPH T2CMETHOD CORRECT_TROPOSPHERE PLANET_SHAPIRO DMX ECL "
                         "EPHVER K96 SWM DMDATA".split())
_NOT_FITTABLE = frozenset("PEPOCH POSEPOCH DMEPOCH TZRMJD TZRFRQ START FINISH NE_SW NHARMS".split())
#: Prefixed numeric keys: DMX ranges (``DMX_0001`` fittable; the range ends, epoch and
#: frequencies not), the FD profile-evolution terms ``FD1``…``FD9`` and the orbital frequency
#: and its derivatives ``FB0``, ``FB1``, … [Hz, Hz/s, …] (fittable).
_PREFIXED = re.compile(r"^(DMX_|DMXR1_|DMXR2_|DMXEP_|DMXF1_|DMXF2_)\d+$|^FD[1-9]$|^FB\d+$")
_PREFIXED_NOT_FITTABLE = re.compile(r"^(DMXR1_|DMXR2_|DMXEP_|DMXF1_|DMXF2_)\d+$")
#: White-noise keys read from the par file (``KEY -flag value x``), see :class:`NoiseTerm`.
NOISE_KEYS = frozenset("EFAC EQUAD T2EFAC T2EQUAD TNEF TNEQ ECORR TNECORR".split())
#: Wideband DM-measurement noise keys (``DMEFAC -flag value f``, ``DMEQUAD -flag value q``
#: [pc cm⁻³]), in :attr:`ParFile.dm_noise`; they scale the tim file's ``-pp_dme``.
DM_NOISE_KEYS = frozenset(("DMEFAC", "DMEQUAD"))
_UNMODELLED = re.compile(r"^(CONSTRAIN|TNRED.*|TNDM.*|TNSUBTRACT.*|RNAMP|RNIDX|INFO)$")
_ALIASES = {"PSRJ": "PSR", "PSRB": "PSR", "E": "ECC", "A1DOT": "XDOT", "LAMBDA": "ELONG",
            "BETA": "ELAT", "PMLAMBDA": "PMELONG", "PMBETA": "PMELAT", "TZRFREQ": "TZRFRQ",
            "CLOCK": "CLK", "RA": "RAJ", "DEC": "DECJ", "SOLARN0": "NE_SW", "NE1AU": "NE_SW",
            "STIGMA": "STIG", "VARSIGMA": "STIG"}
#: tempo2's readParfile rule: |value| > 1e-7 means units of 1e-12 (PINT: always 1e-12 for
#: EPS1DOT/EPS2DOT, the same for every value a real par file holds, ~1e-3 … 1e2).
_E12 = ("PBDOT", "XDOT", "EPS1DOT", "EPS2DOT")
#: A decimal number: ASCII digits only (``re.ASCII``: ``\\d`` would accept Arabic-Indic digits,
#: which ``int``/``Fraction`` read), an optional ``e``/``E``/``D``/``d`` exponent (Fortran).
_NUM = re.compile(r"([+-]?)([0-9]+\.?[0-9]*|\.[0-9]+)(?:[eEdD]([+-]?[0-9]+))?", re.ASCII)
#: Longest number token read.  Par/tim values carry at most ~30 significant digits (an MJD to
#: 1e-20 d); the bound keeps every conversion linear in the token length (Python refuses
#: ``int`` of > 4300 digits anyway, with a message naming neither file nor line).
MAX_NUMBER_CHARS = 200
_F64_MAX = Fraction(np.finfo(np.float64).max)
_F64_TINY = Fraction(np.finfo(np.float64).tiny)  # smallest normal float64, 2.2e-308
# TCB → TDB: x_tdb = x_tcb · IFTE_K**p, p = −(effective time dimension), PINT's rule
_TCB_POWER = {"F0": 1, "F1": 2, "F2": 3, "F3": 4, "DM": 1, "DM1": 2, "DM2": 3, "PMRA": 1,
              "PMDEC": 1, "PMELONG": 1, "PMELAT": 1, "PX": 1, "PB": -1, "A1": -1, "OMDOT": 1,
              "EDOT": 1, "M2": -1, "GAMMA": -1, "EPS1DOT": 1, "EPS2DOT": 1, "H3": -1, "H4": -1,
              **{f"FB{k}": k + 1 for k in range(20)}}
_TCB_EPOCHS = ("PEPOCH", "POSEPOCH", "DMEPOCH", "T0", "TASC")


def is_numeric_key(k: str) -> bool:
    """True for the numeric model keys, fixed (``F0``) or prefixed (``DMX_0001``, ``FD2``)."""
    return k in NUMERIC_KEYS or bool(_PREFIXED.match(k))


@dataclass(frozen=True)
class NoiseTerm:
    """A white-noise line of the par file, ``KEY -flag value x`` (e.g. ``TNEF -group G 0.99``).

    ``kind`` is the canonical key: ``T2EFAC`` (also ``EFAC``), ``T2EQUAD`` (also ``EQUAD``) [µs],
    ``TNEF``, ``TNEQ`` [log10 s], ``ECORR`` (also ``TNECORR``) [µs]; for the wideband DM
    measurements (:attr:`ParFile.dm_noise`) ``DMEFAC`` and ``DMEQUAD`` [pc cm⁻³].  It applies to
    the TOAs whose tim flag ``flag`` (without ``-``) equals ``value``.
    """

    kind: str
    flag: str
    value: str
    x: float
    lineno: int

    def selects(self, tim) -> np.ndarray:
        return np.array([f.get(self.flag) == self.value for f in tim.flags], dtype=bool)


@dataclass(frozen=True)
class DmOffset:
    """A ``DMOFF mjd value [unc]`` node of Tempo2's ``DMMODEL`` (DM offset [pc cm⁻³] at an MJD)."""

    mjd: float
    value: float
    unc: float | None
    lineno: int


_NOISE_CANON = {"EFAC": "T2EFAC", "EQUAD": "T2EQUAD", "TNECORR": "ECORR"}


def _parse_noise(k, ln, file) -> NoiseTerm:
    t = ln.raw_tokens
    if len(t) < 3 or not t[0].startswith("-") or len(t[0]) < 2:
        raise ParseError(f"{ln.key} must be '{ln.key} -flag value number'", file=file, line=ln.lineno)
    x = float(parse_number(t[2], ln.key, file, ln.lineno))
    kind = _NOISE_CANON.get(k, k)
    if kind in ("T2EFAC", "TNEF", "DMEFAC") and not x > 0:
        raise ParseError(f"{ln.key} {t[2]} must be > 0 (a factor on the TOA uncertainties)",
                         file=file, line=ln.lineno)
    if kind in ("T2EQUAD", "ECORR", "DMEQUAD") and x < 0:
        raise ParseError(f"{ln.key} {t[2]} must be >= 0 ({'pc cm^-3' if kind == 'DMEQUAD' else 'us'})",
                         file=file, line=ln.lineno)
    if kind == "TNEQ" and not -300 <= x <= 300:  # 10**x s in µs must be a finite float64
        raise ParseError(f"{ln.key} {t[2]} (log10 s) must be within ±300", file=file,
                         line=ln.lineno)
    return NoiseTerm(kind, t[0][1:], t[1], x, ln.lineno)


def _parse_dmoff(ln, file) -> DmOffset:
    t = ln.raw_tokens
    if len(t) < 2:
        raise ParseError("DMOFF must be 'DMOFF mjd value [uncertainty]'", file=file, line=ln.lineno)
    mjd = float(parse_number(t[0], "the DMOFF MJD", file, ln.lineno))
    val = float(parse_number(t[1], "the DMOFF value", file, ln.lineno))
    unc = float(parse_number(t[2], "the DMOFF uncertainty", file, ln.lineno)) if len(t) > 2 else None
    return DmOffset(mjd, val, unc, ln.lineno)


#: Keys kept as lines (:attr:`ParFile.unused`, written back verbatim) that the noise model reads
#: (:func:`jaxtiming.noise.noise_from_par`: the red and DM power laws, tempo's RNAMP/RNIDX, and
#: T2ECORR): not reported as unused.
NOISE_MODEL_KEYS = frozenset("TNREDAMP TNREDGAM TNREDC TNDMAMP TNDMGAM TNDMC RNAMP RNIDX T2ECORR".split())
#: Recognised settings (:data:`SETTING_KEYS`, kept in :attr:`ParFile.settings`) whose value
#: jaxtiming does not apply (it has one method of its own for each): named in the file's
#: :class:`UnusedParameterWarning`.  Earth orientation (T2CMETHOD) is astropy's, TT → TDB
#: (TIMEEPH) ERFA's ``dtdb``; no tropospheric (CORRECT_TROPOSPHERE) or planetary Shapiro
#: (PLANET_SHAPIRO) delay; DILATEFREQ, K96 and SWM are not read (DDK has the Kopeikin terms,
#: the solar wind is SWM 0); DMX (the width of new DMX bins), MODE and NITS instruct a tempo fit.
#: Not listed: what a model reads, and NTOA, TRES, CHI2R (a previous fit's report).
IGNORED_SETTINGS = frozenset("T2CMETHOD TIMEEPH CORRECT_TROPOSPHERE PLANET_SHAPIRO DILATEFREQ K96 SWM DMX "
                             "MODE NITS".split())


class UnusedParameterWarning(UserWarning):
    """Par keywords that are kept (and written back) but not used by the model, and recognised
    settings whose value is not applied (:data:`IGNORED_SETTINGS`): one warning per file."""


class TCBConversionWarning(UserWarning):
    """A ``UNITS TCB`` par file was converted to TDB on reading."""


def canonical_key(key: str) -> str:
    """Upper-case tempo2 keyword with aliases normalised (``a1dot`` → ``XDOT``)."""
    return _ALIASES.get(key.upper(), key.upper())


def parse_number(tok: str, what: str, file=None, line=None) -> Fraction:
    """Exact value of a decimal string (Fortran ``D`` exponents allowed); ParseError if bad.

    Exact (a :class:`~fractions.Fraction`) because epochs and F0 carry more digits than a
    float64 holds: :func:`split_mjd` and the unit conversions round once, at the end.  The
    cost is bounded before any exact arithmetic: at most :data:`MAX_NUMBER_CHARS` characters,
    ASCII digits only, and the magnitude must be a normal float64 (zero, or 2.2e-308 ≤ |x| ≤
    1.8e308), so ``1e99999999`` is refused from its exponent alone instead of building a
    10**99999999 numerator, and ``1e999``/``1e-400`` are errors rather than inf/0.
    """
    def bad(why):
        short = tok if len(tok) <= 40 else tok[:37] + "..."
        return ParseError(f"{why} '{short}' for {what}", file=file, line=line)

    if len(tok) > MAX_NUMBER_CHARS:
        raise bad(f"number longer than {MAX_NUMBER_CHARS} characters")
    m = _NUM.fullmatch(tok)
    if m is None:
        raise bad("malformed number")
    sign, mant, exp = m.group(1), m.group(2), int(m.group(3) or 0)
    ip, _, fp = mant.partition(".")
    digits = (ip + fp).lstrip("0")
    if not digits:
        return Fraction(0)
    e10 = exp - len(fp)                 # value = int(digits) · 10**e10
    lead = e10 + len(digits) - 1        # 10**lead <= |value| < 10**(lead + 1)
    if lead > 308:
        raise bad("number too large for float64")
    if lead < -309:
        raise bad("number too small for float64 (underflows to 0)")
    x = Fraction(int(digits)) * (Fraction(10) ** e10)
    if x > _F64_MAX:
        raise bad("number too large for float64")
    if x < _F64_TINY:
        raise bad("number too small for float64 (underflows to 0)")
    return -x if sign == "-" else x


def parse_float(tok: str, what: str, file=None, line=None) -> float:
    """:func:`parse_number` rounded to float64 (always finite; ParseError if bad).

    Python's ``float`` of a decimal string is correctly rounded (CPython's dtoa), so it equals
    the float64 rounding of :func:`parse_number`'s exact value; it is used directly when the
    token is well formed and its decimal exponent keeps it far inside the normal range (the
    edges, where "too large"/"too small" depends on the exact value, take the exact path).  A
    tim file's frequencies and errors and a clock file's rows are ~500,000 numbers per release,
    and the exact path for all of them would be a third of the reading time."""
    if len(tok) <= MAX_NUMBER_CHARS:
        m = _NUM.fullmatch(tok)
        if m is not None:
            sign, mant, exp = m.group(1), m.group(2), m.group(3)
            ip, _, fp = mant.partition(".")
            digits = (ip + fp).lstrip("0")
            if not digits:
                return 0.0                      # as float(Fraction(0)), whatever the sign
            lead = int(exp or 0) - len(fp) + len(digits) - 1
            if -300 < lead < 300:
                return float(f"{sign}{mant}e{exp or 0}")
    return float(parse_number(tok, what, file, line))


#: An MJD written as plain digits (the common case, split without exact arithmetic).
_PLAIN_MJD = re.compile(r"[0-9]{1,8}(\.[0-9]*)?", re.ASCII)

#: Widest MJD accepted: beyond the span of any JPL ephemeris (DE441: years −13200 to +17191,
#: about MJD ±6e6), and small enough that ``int`` MJDs fit int64 with room for offsets.
MJD_LIMIT = 10**7


def split_mjd(tok: str, what: str = "MJD", file=None, line=None) -> tuple[int, float]:
    """``(int, frac)`` of an MJD string, ``0 <= frac < 1`` the correctly rounded float64 of the
    exact fractional part (no digit lost to the integer part); ``|MJD| < MJD_LIMIT``."""
    if len(tok) <= MAX_NUMBER_CHARS and _PLAIN_MJD.fullmatch(tok):
        ip, _, fp = tok.partition(".")
        i, f = int(ip), float("0." + (fp or "0"))
    else:
        v = parse_number(tok, what, file, line)
        if abs(v) >= MJD_LIMIT:
            raise ParseError(f"{what} {tok} is outside ±{MJD_LIMIT:.0e} (no ephemeris spans it)",
                             file=file, line=line)
        i = math.floor(v)
        f = float(v - i)
    if i >= MJD_LIMIT:
        raise ParseError(f"{what} {tok} is outside ±{MJD_LIMIT:.0e} (no ephemeris spans it)",
                         file=file, line=line)
    return (i + 1, 0.0) if f == 1.0 else (i, f)


def format_mjd(mjd_int: int, mjd_frac: float, min_decimals: int = 20) -> str:
    """``int.frac`` string (at least ``min_decimals`` decimals) that :func:`split_mjd` reads
    back to exactly ``(mjd_int, mjd_frac)``."""
    whole = math.floor(mjd_frac)
    mjd_int, mjd_frac = int(mjd_int) + whole, float(mjd_frac) - whole
    digits = format(Decimal(repr(mjd_frac)), "f").partition(".")[2]
    return f"{mjd_int}.{digits.ljust(min_decimals, '0')}"


def format_exact(x) -> str:
    """The shortest decimal string that reads back as ``x`` held as a float64 plus a sub-ulp
    remainder: its float64 is ``float(x)`` and the rest (the decimal minus that float64, rounded to
    float64) is ``float(x − float(x))`` — how the par reader keeps F0 (:func:`parse_number`, then
    ``jaxtiming.pulsar.f0_remainder``) and how a fit holds it (F0 + ``f0_lo``).  ``x``: a float,
    int, :class:`~fractions.Fraction` or :class:`~decimal.Decimal`; a value that is a float64
    gives ``repr`` (17 significant digits at most), one with a remainder ~33.

    Host-side Python; no JAX transforms apply.
    """
    if isinstance(x, (float, np.floating)) and not math.isfinite(x):
        return repr(float(x))
    q = Fraction(x)
    h = float(q)
    lo = float(q - Fraction(h))
    if lo == 0.0:
        return repr(h)
    for digits in range(17, 61):
        with decimal.localcontext() as ctx:
            ctx.prec, ctx.rounding = digits, decimal.ROUND_HALF_EVEN
            text = str(Decimal(q.numerator) / Decimal(q.denominator))
        back = Fraction(text)
        if float(back) == h and float(back - Fraction(h)) == lo:
            break
    return text


def _reads_as(k: str, text: str, x: Fraction) -> bool:
    """Whether the par value ``text`` of ``k`` reads back as ``x`` (model units: the same float64
    and remainder)."""
    try:
        t = parse_number(text, "")
    except ParseError:
        return False
    if k in _E12 and abs(t) > Fraction(1, 10**7):
        t = t / 10**12
    return float(t) == float(x) and float(t - Fraction(float(t))) == float(x - Fraction(float(x)))


_SEX_INT = re.compile(r"[0-9]+", re.ASCII)
_SEX_LAST = re.compile(r"[0-9]+\.?[0-9]*|\.[0-9]+", re.ASCII)


def _sexagesimal(tok: str, what: str, file=None, line=None) -> Fraction:
    """Exact value of ``[±]h[:m[:s.s]]`` (or ``d:m:s``): one sign at most, every field but the
    last an unsigned integer, the last an unsigned decimal without exponent, minutes and
    seconds < 60."""
    body = tok[1:] if tok[:1] in ("+", "-") else tok
    parts = body.split(":")
    if len(tok) > MAX_NUMBER_CHARS or not 1 <= len(parts) <= 3 \
            or not all(_SEX_INT.fullmatch(p) for p in parts[:-1]) \
            or not _SEX_LAST.fullmatch(parts[-1]):
        raise ParseError(f"malformed sexagesimal '{tok[:40]}' for {what} (expected [+-]hh:mm:ss.s"
                         " with one sign, integer hours/degrees and minutes)", file=file, line=line)
    vals = [parse_number(p, what, file, line) for p in parts]
    if any(v >= 60 for v in vals[1:]):
        raise ParseError(f"'{tok}' for {what}: fields out of range (minutes and seconds must be < 60)", file=file,
                         line=line)
    return (-1 if tok.startswith("-") else 1) * sum(v / 60**i for i, v in enumerate(vals))


def _format_sexagesimal(x: float, min_decimals: int) -> str:
    """``[-]dd:mm:ss.s…``, ≥ ``min_decimals`` decimals, more if needed to read back ``x``."""
    for nd in range(min_decimals, 25):
        a = abs(Fraction(x))
        d, one = math.floor(a), 60 * 10**nd
        m = math.floor((a - d) * 60)
        q = round((a - d - Fraction(m, 60)) * 3600 * 10**nd)
        m, q = (m + 1, q - one) if q >= one else (m, q)
        d, m = (d + 1, 0) if m == 60 else (d, m)
        s = ("-" if math.copysign(1, x) < 0 else "") + \
            f"{d:02d}:{m:02d}:{q // 10**nd:02d}.{q % 10**nd:0{nd}d}"
        if float(_sexagesimal(s, "")) == x:
            return s
    return s


@dataclass(frozen=True)
class ParLine:
    """One non-comment par line: ``key`` as written, the tokens after it, 1-based ``lineno``."""

    key: str
    raw_tokens: tuple[str, ...]
    lineno: int


@dataclass(frozen=True)
class Jump:
    """A par-file JUMP: a time offset ``offset_s`` [s] of the TOAs it selects.

    ``kind`` / ``selector``: ``'flag'`` (``('-fe', 'L-wide')``: flag equal, as strings),
    ``'mjd'`` (``('MJD', lo, hi)``: tempo2's ``lo <= mjd < hi``), ``'freq'`` (``('FREQ', lo,
    hi)`` MHz, ``lo <= f < hi``), ``'tel'`` (``('TEL', site)``: TOAs *at* the site, as tempo
    and PINT do; one tempo2 version jumps the other sites instead), ``'name'`` (``('NAME',
    s)``: TOA names containing ``s``).  ``name`` is ``JUMP1``, ``JUMP2``, … in file order.
    """

    name: str
    kind: str
    selector: tuple[str, ...]
    offset_s: float
    fit: bool
    unc: float | None
    lineno: int

    def selects(self, tim) -> np.ndarray:
        """Boolean mask over the TOAs of ``tim`` (a :class:`~jaxtiming.io.tim.TimFile`)."""
        sel = self.selector
        if self.kind == "flag":  # tim flag keys are stored without the leading '-'
            return np.array([f.get(sel[0][1:]) == sel[1] for f in tim.flags], dtype=bool)
        if self.kind in ("mjd", "freq"):
            x = tim.mjd_int + tim.mjd_frac if self.kind == "mjd" else np.asarray(tim.freq_mhz)
            lo, hi = (parse_float(v, f"the JUMP {sel[0]} range") for v in sel[1:3])
            return (x >= lo) & (x < hi)  # parse_float: float() would refuse Fortran '55000D0'
        if self.kind == "tel":
            return np.asarray(tim.site) == get_site(sel[1]).code
        return np.array([sel[1] in s for s in tim.names], dtype=bool)


@dataclass(frozen=True)
class DmJump:
    """A wideband ``DMJUMP``: an offset of the DM *measurements* (``-pp_dm``) of the TOAs it
    selects, ``value`` [pc cm⁻³]; the dispersion delay is not changed (tempo, PINT's
    ``DispersionJump``).  The selection grammar is JUMP's (``kind``, ``selector``: see
    :class:`Jump`); ``name`` is ``DMJUMP1``, ``DMJUMP2``, … in file order.  The model DM of a
    selected TOA is DM(t) − value (PINT's sign)."""

    name: str
    kind: str
    selector: tuple[str, ...]
    value: float
    fit: bool
    unc: float | None
    lineno: int

    selects = Jump.selects


@dataclass(frozen=True)
class ParFile:
    """An interpreted par file; treat as immutable (use :func:`dataclasses.replace`).

    Attributes
    ----------
    path : str or None
    psr : str — pulsar name (PSRJ, else PSR, else PSRB)
    params : dict[str, float] — numeric model values (module docstring for units), JUMPn too
    epochs : dict[str, (int, float)] — exact epochs (PEPOCH, POSEPOCH, DMEPOCH, T0, TASC,
        TZRMJD, START, FINISH)
    fit : frozenset[str] — fitted parameters (fit flag 1 or 2), JUMPn included
    uncertainties : dict[str, float] — same units as ``params``
    flags : dict[str, int] — raw fit flag of every key that had one
    binary, units, ephem, clock : str or None — BINARY (upper case, kept even when unknown),
        'TDB' or 'TCB', EPHEM, CLK/CLOCK (e.g. 'TT(BIPM2015)'; None means tempo2's TT(TAI))
    sini_kin : bool — ``SINI KIN`` (SINI derived from KIN)
    coords : {'equatorial', 'ecliptic'}
    jumps : tuple of Jump
    settings : dict[str, str] — other recognised non-numeric keys (TZRSITE, MODE, …)
    unused : tuple of ParLine — keys the timing model does not use, written back verbatim (the
        noise model reads :data:`NOISE_MODEL_KEYS` from them)
    lines : tuple of ParLine — every line, in file order
    tcb_converted : bool — the file was UNITS TCB and has been converted to TDB
    value_text : dict[str, str] — the file's value text, for keys still holding it
    noise : tuple of NoiseTerm — EFAC/EQUAD/T2EFAC/T2EQUAD/TNEF/TNEQ/ECORR lines, in file order
    dmmodel : None or (value, fit) — Tempo2 ``DMMODEL``: ``value`` None means ``DMMODEL DM``
        (the mean DM is the DM parameter)
    dmoff : tuple of DmOffset — the ``DMOFF`` nodes of the DMMODEL
    dm_noise : tuple of NoiseTerm — the wideband ``DMEFAC``/``DMEQUAD`` lines, in file order
    dmjumps : tuple of DmJump — the wideband ``DMJUMP`` lines (values also in ``params`` as
        ``DMJUMPn``, fitted ones in ``fit``)
    """

    path: str | None
    psr: str
    params: dict[str, float]
    epochs: dict[str, tuple[int, float]]
    fit: frozenset[str]
    uncertainties: dict[str, float]
    flags: dict[str, int] = field(default_factory=dict)
    binary: str | None = None
    units: str = "TDB"
    ephem: str | None = None
    clock: str | None = None
    sini_kin: bool = False
    coords: str = "equatorial"
    jumps: tuple[Jump, ...] = ()
    settings: dict[str, str] = field(default_factory=dict)
    unused: tuple[ParLine, ...] = ()
    lines: tuple[ParLine, ...] = ()
    tcb_converted: bool = False
    value_text: dict[str, str] = field(default_factory=dict, repr=False)
    noise: tuple[NoiseTerm, ...] = ()
    dmmodel: tuple | None = None
    dmoff: tuple[DmOffset, ...] = ()
    dm_noise: tuple[NoiseTerm, ...] = ()
    dmjumps: tuple[DmJump, ...] = ()

    @property
    def dmdata(self) -> bool:
        """``DMDATA 1``: the tim file's wideband DM measurements (``-pp_dm``) are data of the fit."""
        return self.settings.get("DMDATA", "0").split()[0].upper() in _BOOL_TRUE

    def raw(self, key: str) -> str:
        """Original text ``"KEY tokens…"`` of the first line for ``key`` (aliases, ``JUMPn``)."""
        k = canonical_key(key)
        jl = [j.lineno for j in self.jumps if j.name == k]
        hits = [ln for ln in self.lines if (ln.lineno in jl if jl else canonical_key(ln.key) == k)]
        if not hits:
            raise KeyError(f"{key} is not in {self.path or 'this par file'}")
        return " ".join((hits[0].key,) + hits[0].raw_tokens)


_TOKEN = re.compile(r"[^ \t\r\v\f]+")
_ASCII_BAD = re.compile(r"[\x00-\x08\x0e-\x1f\x7f]")
_KEYWORD = re.compile(r"[A-Za-z][A-Za-z0-9_]*", re.ASCII)


def text_lines(text: str) -> list[str]:
    """Lines of a par/tim/clock file as tempo2 reads them (``fgets``): split at ``\\n`` only.

    ``str.splitlines`` would also split at ``\\v \\f \\x1c-\\x1e \\x85 U+2028 U+2029`` and
    at a lone ``\\r`` (so a comment could hide a live line, and line numbers would drift); a
    ``\\r`` before the ``\\n`` (CRLF) and any other ``\\r`` are whitespace, as in tempo2.
    """
    return text.split("\n")


def tokens(line: str) -> list[str]:
    """Whitespace-separated tokens, whitespace being C's ``isspace`` (space, ``\\t \\r \\v
    \\f``) only: ``str.split()`` would also split at U+00A0, U+2028, ``\\x1c``…"""
    return _TOKEN.findall(line)


def check_characters(line: str, file=None, lineno=None) -> None:
    """ParseError naming the first character of a (non-comment) line that cannot belong in a
    par/tim/clock line: ASCII control characters other than whitespace, Unicode control,
    format (e.g. U+200F right-to-left mark), separator, private-use or unassigned characters,
    and U+FFFD (an undecodable byte of a non-UTF-8 file)."""
    if line.isascii():
        m = _ASCII_BAD.search(line)
        bad = None if m is None else m.start()
    else:
        bad = next((i for i, c in enumerate(line) if (c == "\ufffd" or (
            unicodedata.category(c)[0] in "CZ" and c not in " \t\r\v\f"))), None)
    if bad is not None:
        c = line[bad]
        name = "undecodable byte" if c == "\ufffd" else unicodedata.name(c, unicodedata.category(c))
        raise ParseError(f"invalid character U+{ord(c):04X} ({name}) in column {bad + 1}",
                         file=file, line=lineno)


def parse_par_lines(text: str, path=None) -> list[ParLine]:
    """Stage 1: par text → :class:`ParLine` list (blank, ``#…`` and ``C …`` lines dropped).

    Lines split as :func:`text_lines`, tokens as :func:`tokens`; ParseError (``path:line``)
    for an invalid character (:func:`check_characters`) or a keyword that is not a letter
    followed by letters, digits and ``_`` (e.g. ``-DMXR1_0047``, ``1e99999``)."""
    file = None if path is None else str(path)
    out = []
    for i, ln in enumerate(text_lines(text), 1):
        t = tokens(ln)
        if not t or t[0].startswith("#") or t[0] == "C":
            continue
        check_characters(ln, file, i)
        if not _KEYWORD.fullmatch(t[0]):
            raise ParseError(f"invalid keyword '{t[0][:40]}' (a par keyword is a letter followed "
                             "by letters, digits or '_')", file=file, line=i)
        out.append(ParLine(t[0], tuple(t[1:]), i))
    return out


def _value_flag_unc(k, toks, file, line):
    """(value token, flag or None, uncertainty Fraction or None) of ``KEY value [flag] [unc]``."""
    if not toks or len(toks) > 3:
        raise ParseError(f"{k}: " + ("no value" if not toks else "too many columns (expected "
                         "'value [flag] [uncertainty]')"), file=file, line=line)
    flag = int(toks[1]) if len(toks) > 1 and toks[1] in ("0", "1", "2") else None
    if len(toks) == 3 and flag is None:
        raise ParseError(f"{k}: fit flag must be 0 or 1, not '{toks[1]}'", file=file, line=line)
    unc = None
    if len(toks) == 3 or (len(toks) == 2 and flag is None):
        unc = parse_number(toks[-1], f"the uncertainty of {k}", file, line)
        if unc < 0:
            raise ParseError(f"{k}: negative uncertainty {toks[-1]}", file=file, line=line)
    return toks[0], flag, unc


def _parse_jump(idx, ln, file, what: str = "JUMP") -> Jump:
    """One ``JUMP`` (or, ``what="DMJUMP"``, ``DMJUMP``: the same grammar) line."""
    t, head = ln.raw_tokens, (ln.raw_tokens[0].upper() if ln.raw_tokens else "")
    kind = head.lower() if head in ("MJD", "FREQ", "TEL", "NAME") else \
        "flag" if head.startswith("-") else None
    nsel = 3 if kind in ("mjd", "freq") else 2
    if kind is None or len(t) < nsel:
        raise ParseError(f"{what} must be '{what} -flag value offset [fit] [unc]' or '{what} MJD|FREQ "
                         f"lo hi …', '{what} TEL site …', '{what} NAME s …'", file=file,
                         line=ln.lineno)
    for s in t[1:nsel] if nsel == 3 else ():
        parse_number(s, f"the {what} {head} range", file, ln.lineno)
    if len(t) == nsel:  # tempo2: no offset given → 0, fitted
        return Jump(f"{what}{idx}", kind, t, 0.0, True, None, ln.lineno)
    v, flag, unc = _value_flag_unc(what, t[nsel:], file, ln.lineno)
    return Jump(f"{what}{idx}", kind, t[:nsel], float(parse_number(v, what, file, ln.lineno)),
                flag in (1, 2), None if unc is None else float(unc), ln.lineno)


def _numeric(k, ln, file, out):
    """Interpret one numeric line into the dicts of ``out``."""
    params, epochs, unc, flags, text = out
    v, flag, u = _value_flag_unc(k, ln.raw_tokens, file, ln.lineno)
    if k in ("RAJ", "DECJ"):
        x = _sexagesimal(v, k, file, ln.lineno)
        if not (0 <= x < 24 if k == "RAJ" else abs(x) <= 90):
            raise ParseError(f"{k} {v} is outside " + ("0h-24h" if k == "RAJ" else "±90°"),
                             file=file, line=ln.lineno)
        val = -0.0 if x == 0 and v.startswith("-") else float(x)
        u = None if u is None else u / 3600  # s of time → h; arcsec → deg
    elif k == "TZRFRQ" and v.lower() in ("inf", "infinity"):
        val = math.inf
    else:
        x = parse_number(v, k, file, ln.lineno)
        if k in _E12 and abs(x) > Fraction(1, 10**7):
            x, u = x / 10**12, None if u is None else u / 10**12
        val = float(x)
        if k in EPOCH_KEYS:
            epochs[k] = split_mjd(v, k, file, ln.lineno)
    params[k], text[k] = val, v
    if u is not None:
        unc[k] = float(u)
    if flag is not None:
        flags[k] = flag


#: Integer settings (EPHVER is not one: real files say ``EPHVER TEMPO2``; TRES and CHI2R are
#: a previous fit's report, kept as text).
_INT_SETTINGS = frozenset("MODE NTOA NITS".split())
#: Spellings of a boolean setting (DMDATA): tempo's 0/1 and PINT's written Y/N (its ``boolParameter``).
_BOOL_TRUE = ("1", "Y", "YES", "T", "TRUE")
_BOOL_FALSE = ("0", "N", "NO", "F", "FALSE")


def _check_setting(k, ln, file) -> None:
    """MODE, NTOA and NITS must be non-negative integers."""
    v = ln.raw_tokens[0]
    if k in _INT_SETTINGS and not re.fullmatch(r"[0-9]{1,12}", v, re.ASCII):
        raise ParseError(f"{ln.key} must be a non-negative integer, not '{v[:40]}'", file=file,
                         line=ln.lineno)
    if k == "DMDATA" and v.upper() not in _BOOL_TRUE + _BOOL_FALSE:
        raise ParseError(f"{ln.key} must be 0 or 1 (or Y/N), not '{v[:40]}'", file=file, line=ln.lineno)


def interpret_par(lines: list[ParLine], path=None) -> ParFile:
    """Stage 2: :class:`ParLine` list → :class:`ParFile` (validated; no TCB conversion)."""
    file = None if path is None else str(path)
    if not lines:
        raise ParseError("empty par file: no parameter lines", file=file)
    out = params, epochs, unc, flags, text = {}, {}, {}, {}, {}
    settings, names, jumps, unused, seen, sini_kin = {}, {}, [], [], {}, False
    noise, dmoff, dmmodel, dm_noise, dmjumps = [], [], None, [], []
    for ln in lines:
        k = canonical_key(ln.key)
        if k == "JUMP":
            jumps.append(_parse_jump(len(jumps) + 1, ln, file))
            continue
        if k == "DMJUMP":
            j = _parse_jump(len(dmjumps) + 1, ln, file, what="DMJUMP")
            dmjumps.append(DmJump(f"DMJUMP{len(dmjumps) + 1}", j.kind, j.selector, j.offset_s,
                                  j.fit, j.unc, j.lineno))
            continue
        if k in NOISE_KEYS:
            noise.append(_parse_noise(k, ln, file))
            continue
        if k in DM_NOISE_KEYS:
            dm_noise.append(_parse_noise(k, ln, file))
            continue
        if k == "DMOFF":
            dmoff.append(_parse_dmoff(ln, file))
            continue
        if k == "DMMODEL":
            t = ln.raw_tokens
            if not t:
                raise ParseError("DMMODEL has no value", file=file, line=ln.lineno)
            val = None if t[0].upper() == "DM" else float(parse_number(t[0], "DMMODEL", file, ln.lineno))
            dmmodel = (val, len(t) > 1 and t[1] in ("1", "2"))
            continue
        if is_numeric_key(k) or k in SETTING_KEYS:
            dk = ln.key.upper() if k == "PSR" else k  # PSRJ and PSRB may both be given
            if dk in seen:
                raise ParseError(f"{ln.key} given twice (first on line {seen[dk]})",
                                 file=file, line=ln.lineno)
            seen[dk] = ln.lineno
        if k == "SINI" and ln.raw_tokens[:1] and ln.raw_tokens[0].upper() == "KIN":
            sini_kin = True
        elif is_numeric_key(k):
            _numeric(k, ln, file, out)
        elif k in SETTING_KEYS:
            if not ln.raw_tokens:
                raise ParseError(f"{ln.key} has no value", file=file, line=ln.lineno)
            if k == "PSR":
                names.setdefault(ln.key.upper(), ln.raw_tokens[0])
            else:
                _check_setting(k, ln, file)
                settings[k] = " ".join(ln.raw_tokens)
        else:
            unused.append(ln)
    psr = names.get("PSRJ") or names.get("PSR") or names.get("PSRB")
    pos = "ELONG/ELAT" if "ELONG" in params or "ELAT" in params else "RAJ/DECJ"
    spin = {"F1", "F2", "F3"} & set(params)
    for what, ok in [("PSR/PSRJ (pulsar name)", psr is not None), ("F0", "F0" in params),
                     (pos, all(c in params for c in pos.split("/"))),
                     ("PEPOCH (F1 is set)", "PEPOCH" in params or not spin)]:
        if not ok:
            raise ParseError(f"missing required parameter {what}", file=file)
    for k, ok, msg in [("F0", lambda v: v > 0, "F0 must be > 0"), ("PB", lambda v: v > 0, "PB "
                       "must be > 0"), ("ECC", lambda v: 0 <= v < 1, "ECC must be in [0, 1)"),
                       ("SINI", lambda v: 0 <= v <= 1, "SINI must be in [0, 1]"),
                       ("KIN", lambda v: 0 <= v <= 180, "KIN must be in [0°, 180°]")]:
        if k in params and not ok(params[k]):
            raise ParseError(f"impossible value {k} = {params[k]!r}: {msg}", file=file,
                             line=seen[k])
    fit = {k for k, f in flags.items() if f in (1, 2) and k not in _NOT_FITTABLE
           and not _PREFIXED_NOT_FITTABLE.match(k)}
    for j in jumps:
        params[j.name] = j.offset_s
        unc.update({j.name: j.unc} if j.unc is not None else {})
        fit.update({j.name} if j.fit else ())
    for j in dmjumps:
        params[j.name] = j.value
        unc.update({j.name: j.unc} if j.unc is not None else {})
        fit.update({j.name} if j.fit else ())
    units = settings.get("UNITS", "TDB").split()[0].upper()
    _warn_unused(file, unused, settings, seen)
    return ParFile(path=file, psr=psr, params=params, epochs=epochs, fit=frozenset(fit),
                   uncertainties=unc, flags=flags, binary=settings.get("BINARY", "").upper()
                   .split()[0] if "BINARY" in settings else None,
                   units="TCB" if units == "SI" else units, ephem=settings.get("EPHEM"),
                   clock=settings.get("CLK"), sini_kin=sini_kin,
                   coords="ecliptic" if pos == "ELONG/ELAT" else "equatorial", jumps=tuple(jumps),
                   settings=settings, unused=tuple(unused), lines=tuple(lines), value_text=text,
                   noise=tuple(noise), dmmodel=dmmodel, dmoff=tuple(dmoff), dm_noise=tuple(dm_noise),
                   dmjumps=tuple(dmjumps))


def _warn_unused(file, unused, settings, seen) -> None:
    """One :class:`UnusedParameterWarning` for a file: the keys kept but not used (not those the
    noise model reads, :data:`NOISE_MODEL_KEYS`), with their lines, and the recognised settings
    that are not applied (:data:`IGNORED_SETTINGS`), with their values and lines."""
    kept = [u for u in unused if u.key.upper() not in NOISE_MODEL_KEYS]
    ignored = sorted((k for k in settings if k in IGNORED_SETTINGS), key=lambda k: seen.get(k, 0))
    if not kept and not ignored:
        return
    parts = []
    if kept:
        keys = list(dict.fromkeys(u.key for u in kept))
        where = {k: [str(u.lineno) for u in kept if u.key == k] for k in keys}
        known = [k for k in keys if _UNMODELLED.match(k.upper())]
        parts.append(f"{len(keys)} keyword(s) kept but not used by the jaxtiming model (written back unchanged): "
                     + ", ".join(f"{k} (line{'s' if len(where[k]) > 1 else ''} {', '.join(where[k])})" for k in keys)
                     + (f" (recognised but unmodelled: {', '.join(known)})" if known else ""))
    if ignored:
        parts.append(f"{len(ignored)} setting(s) recognised but not applied (jaxtiming's own method applies): "
                     + ", ".join(f"{k} {settings[k]} (line {seen[k]})" for k in ignored))
    warnings.warn(f"{file or 'par text'}: " + "; ".join(parts), UnusedParameterWarning, stacklevel=5)


def convert_tcb_to_tdb(parfile: ParFile) -> ParFile:
    """Approximate TCB → TDB conversion of a par file's values (a new :class:`ParFile`).

    Notes
    -----
    PINT's scheme (``pint.models.tcb_conversion``; Irwin & Fukushima 1999 constants, as in
    tempo2): epochs PEPOCH, POSEPOCH, DMEPOCH, T0, TASC go to ``(t − IFTE_MJD0)/IFTE_K +
    IFTE_MJD0`` (exactly, on the ``(int, frac)`` pair); a quantity whose effective dimension
    is time**n goes to ``x·IFTE_K**(−n)``: F_k (n = −k−1), DM_k (n = −k−1: DMconst·DM),
    PMRA/PMDEC/PMELONG/PMELAT, PX (PX·c/AU), OMDOT, EDOT, EPS1DOT, EPS2DOT (n = −1), FB_k
    (n = −k−1), PB, A1 (A1/c), M2 (GM2/c³), GAMMA, H3, H4 (n = 1); uncertainties alike.
    Left as they are: RAJ/DECJ and other
    dimensionless values, TZRMJD, TZRFRQ, START/FINISH (site times/frequencies), JUMPs
    (TOA-side offsets; ≤ 1e-14 s either way), NE_SW, and the unused keys (DMX…, FD…, noise).
    The result is approximate: refit.  A par file already in TDB is returned unchanged.
    """
    if parfile.units != "TCB":
        return parfile
    params, unc, epochs = dict(parfile.params), dict(parfile.uncertainties), dict(parfile.epochs)
    text = dict(parfile.value_text)
    for k, p in _TCB_POWER.items():
        if k in params:
            params[k] *= IFTE_K**p
            unc.update({k: unc[k] * IFTE_K**p} if k in unc else {})
            text.pop(k, None)
            if not (math.isfinite(params[k]) and math.isfinite(unc.get(k, 0.0))):
                line = next((ln.lineno for ln in parfile.lines if canonical_key(ln.key) == k), None)
                raise ParseError(f"{k} overflows float64 in the TCB -> TDB conversion",
                                 file=parfile.path, line=line)
    for k in _TCB_EPOCHS:
        if k in epochs:
            i, f = epochs[k]
            f -= float((i - IFTE_MJD0) + Fraction(f)) * (IFTE_KM1 / IFTE_K)
            i, f = i + math.floor(f), f - math.floor(f)
            epochs[k], params[k] = (i, f), float(i + Fraction(f))
            unc.update({k: unc[k] / IFTE_K} if k in unc else {})
            text.pop(k, None)
    return dataclasses.replace(parfile, params=params, uncertainties=unc, epochs=epochs,
                               units="TDB", tcb_converted=True, value_text=text)


def parse_par(text: str, *, path=None, tcb: str = "convert") -> ParFile:
    """Parse par-file text (``path`` is only used in messages); see :func:`read_par`."""
    if tcb not in ("convert", "refuse"):
        raise ValueError(f"tcb must be 'convert' or 'refuse', not {tcb!r}")
    pf = interpret_par(parse_par_lines(text, path), path)
    if pf.units == "TCB":
        line = next((ln.lineno for ln in pf.lines if ln.key.upper() == "UNITS"), None)
        if tcb == "refuse":
            raise ParseError("UNITS TCB par file refused (tcb='refuse'): read it with tcb="
                             "'convert' or convert it with 'tempo2 -gr transform'", file=pf.path,
                             line=line)
        warnings.warn(f"{pf.path or 'par text'}: UNITS TCB converted to TDB (approximate, "
                      "IFTE_K scaling as in PINT; refit before trusting the values)",
                      TCBConversionWarning, stacklevel=3)
        pf = convert_tcb_to_tdb(pf)
    return pf


def read_par(path, *, tcb: str = "convert") -> ParFile:
    """Read a tempo2 par file.

    Parameters
    ----------
    path : str or path-like
    tcb : {'convert', 'refuse'}, keyword-only
        For ``UNITS TCB`` (or tempo2's ``SI``): convert to TDB (:func:`convert_tcb_to_tdb`)
        with a :class:`TCBConversionWarning` naming the file, or raise :class:`ParseError`.

    Returns
    -------
    ParFile
        Unused keys (not :data:`NOISE_MODEL_KEYS`, which the noise model reads) and recognised
        settings that are not applied (:data:`IGNORED_SETTINGS`, e.g. ``T2CMETHOD TEMPO``) are
        listed in one :class:`UnusedParameterWarning` naming the file.

    Raises
    ------
    ParseError
        One ``"<file>:<line>: <reason>"``: malformed number (:func:`parse_number`: ASCII
        digits, ≤ 200 characters, within the normal float64 range), invalid character or
        keyword (:func:`parse_par_lines`), MJD outside ±1e7, missing required key (name, F0,
        RAJ/DECJ or ELONG/ELAT, PEPOCH when F1 is set), empty file, impossible value (F0 ≤ 0,
        PB ≤ 0, ECC ∉ [0, 1), SINI ∉ [0, 1], KIN ∉ [0, 180]), bad columns, duplicate key.
    """
    try:
        with open(path, encoding="utf-8", errors="replace", newline="") as fh:
            text = fh.read()
    except OSError as exc:
        raise ParseError(f"cannot read par file: {exc.strerror}", file=str(path)) from None
    return parse_par(text, path=os.fspath(path), tcb=tcb)


def _exact_str(k, pf, x: Fraction, orig):
    """The text of an exact value (a Fraction): every digit the reader keeps — an epoch as its
    exact ``(int, frac)``, any other key by :func:`format_exact` (F0 with its remainder)."""
    if k in ("RAJ", "DECJ"):
        return _value_str(k, pf, float(x), orig)
    if k in EPOCH_KEYS:
        i = math.floor(x)
        f = float(x - i)
        i, f = (i + 1, 0.0) if f == 1.0 else (i, f)
        if orig is not None and pf.value_text.get(k) == orig and pf.epochs.get(k) == (i, f):
            return orig
        return format_mjd(i, f, min_decimals=1)
    if orig is not None and pf.value_text.get(k) == orig and _reads_as(k, orig, x):
        return orig  # unchanged: keep the file's digits
    return format_exact(x * 10**12 if k in _E12 and abs(x) > Fraction(1, 10**7) else x)


def _value_str(k, pf, v, orig):
    if isinstance(v, (Fraction, Decimal)):
        return _exact_str(k, pf, Fraction(v), orig)
    if orig is not None and pf.value_text.get(k) == orig and pf.params.get(k) == v:
        return orig  # unchanged: keep the file's digits
    if k in ("RAJ", "DECJ"):
        return ("+" if k == "DECJ" and math.copysign(1, v) > 0 else "") + \
            _format_sexagesimal(v, 10 if k == "RAJ" else 9)
    if k in EPOCH_KEYS:
        i, f = pf.epochs[k] if pf.params.get(k) == v and k in pf.epochs else \
            (math.floor(v), v - math.floor(v))
        return format_mjd(i, f, min_decimals=1)
    return repr(float(v * 1e12 if k in _E12 and abs(v) > 1e-7 else v))


def _num_line(k, pf, p, u, orig=None) -> str:
    toks = [_value_str(k, pf, p[k], orig)]
    if k in pf.fit or k in u or k in pf.flags:
        toks.append("1" if k in pf.fit else str(pf.flags.get(k, 0) if k in _NOT_FITTABLE else 0))
    if k in u:
        scale = 3600 if k in ("RAJ", "DECJ") else 1e12 if k in _E12 and abs(p[k]) > 1e-7 else 1
        toks.append(repr(float(u[k] * scale)))
    return f"{k:<15} " + " ".join(toks)


def write_par(parfile: ParFile, path_or_stream, params=None, uncertainties=None) -> None:
    """Write a tempo2-readable par file, optionally with new values/uncertainties.

    Parameters
    ----------
    parfile : ParFile
    path_or_stream : str, path-like or text stream
    params, uncertainties : dict, optional
        New values in model units (as :attr:`ParFile.params`, ``JUMPn`` included); numeric
        keys missing from the file are appended.  Unchanged values keep the file's digits, new
        ones are written with ``repr`` precision, RAJ/DECJ with at least 10/9 decimals of
        seconds and more when needed to read back the same float64.  A value given exactly, as a
        :class:`~fractions.Fraction` or :class:`~decimal.Decimal` (a fit's F0 with its sub-ulp
        remainder, a fitted epoch: :meth:`jaxtiming.fit.FitResult.par_values`), is written with
        every digit the reader keeps (:func:`format_exact`; epochs as their exact ``(int,
        frac)``), so that it reads back as the same value.  Unused lines are written back
        verbatim; comments are dropped.
    """
    p, u = {**parfile.params, **(params or {})}, {**parfile.uncertainties, **(uncertainties or {})}
    bad = [k for k in {**(params or {}), **(uncertainties or {})}
           if not is_numeric_key(k) and not (k.startswith(("JUMP", "DMJUMP")) and k in parfile.params)]
    if bad:
        raise ValueError(f"write_par: cannot write {sorted(bad)}: not par-file model keys")
    out = [f"# written by jaxtiming from {parfile.path or 'memory'}"
           + (" (converted from TCB)" if parfile.tcb_converted else "")]
    jumps, dmjumps, done = iter(parfile.jumps), iter(parfile.dmjumps), set()
    for ln in parfile.lines:
        k = canonical_key(ln.key)
        if k in ("JUMP", "DMJUMP"):
            j = next(jumps if k == "JUMP" else dmjumps)
            rest = ln.raw_tokens[len(j.selector):]
            start = j.offset_s if k == "JUMP" else j.value
            v = rest[0] if rest and p[j.name] == start else repr(float(p[j.name]))
            out.append(" ".join([k, *j.selector, v, "1" if j.fit else "0"]
                                + ([repr(float(u[j.name]))] if j.name in u else [])))
        elif k == "SINI" and parfile.sini_kin:
            out.append("SINI KIN")
        elif is_numeric_key(k):
            out.append(_num_line(k, parfile, p, u, ln.raw_tokens[0]))
            done.add(k)
        elif k == "UNITS":
            out.append(f"{'UNITS':<15} {parfile.units}")
        else:
            out.append(" ".join((ln.key,) + ln.raw_tokens))
    out += [_num_line(k, parfile, p, u) for k in p if is_numeric_key(k) and k not in done]
    text = "\n".join(out) + "\n"
    if hasattr(path_or_stream, "write"):
        path_or_stream.write(text)
    else:
        with open(path_or_stream, "w", encoding="utf-8") as fh:
            fh.write(text)
