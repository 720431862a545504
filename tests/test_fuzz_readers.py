"""Hostile input: property-based fuzzing of the par, tim and clock-file readers, and one
regression test per bug class the fuzzing found (jaxtiming issue 20).

Property (every reader): a mutated real file is either read into a valid object (every numeric
field finite — infinite frequency excepted, it is tempo2's spelling of frequency 0 — and TOA
uncertainties > 0) or refused with a :class:`ParseError` whose message starts with the file
name and whose line, when given, is a line of that file.  Nothing else may escape, and no
example may run longer than ``HARD_TIMEOUT_S`` (a SIGALRM, so a hang fails instead of
stalling CI) or hypothesis's ``deadline``.

The seed lines are real: taken from the par, tim and clock files of ``/work/shared/data``.
Profiles: ``ci`` (default, ``CI_EXAMPLES`` per reader, the file runs in ~20 s) and ``long``
(``JAXTIMING_FUZZ=long``: ``LONG_EXAMPLES`` per reader).  With ``JAXTIMING_FUZZ_REPORT=path``
the outcome counts per reader are written there as JSON.
"""

from __future__ import annotations

import collections
import json
import math
import os
import pathlib
import re
import signal
import time
import warnings
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxtiming.errors import ParseError
from jaxtiming.io.par import parse_par, read_par
from jaxtiming.io.tim import read_tim
from jaxtiming.toas.clock import ClockFile
from jaxtiming.toas.observatory import load_sites

CI_EXAMPLES = 200
LONG_EXAMPLES = 10_000
#: Per-example limits.  The slowest honest example (a 100k-character line) reads in ~50 ms;
#: the hang this guards against took 150 s.  The deadline is generous for a loaded 2-core CI.
DEADLINE = timedelta(seconds=3)
HARD_TIMEOUT_S = 20

_common = dict(deadline=DEADLINE, derandomize=False, print_blob=True, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                      HealthCheck.function_scoped_fixture])
settings.register_profile("jaxtiming-ci", max_examples=CI_EXAMPLES, **_common)
settings.register_profile("jaxtiming-long", max_examples=LONG_EXAMPLES, **_common)
PROFILE = "jaxtiming-long" if os.environ.get("JAXTIMING_FUZZ") == "long" else "jaxtiming-ci"

OUTCOMES: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    path = os.environ.get("JAXTIMING_FUZZ_REPORT")
    if path and OUTCOMES:
        pathlib.Path(path).write_text(json.dumps({k: dict(v) for k, v in OUTCOMES.items()},
                                                 indent=1))


class Hang(Exception):
    pass


def _alarm(_sig, _frame):
    raise Hang(f"reader ran longer than {HARD_TIMEOUT_S} s")


def _run(reader: str, fn, files: list[pathlib.Path], check):
    """Call ``fn()``, classify the outcome, assert the property."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HARD_TIMEOUT_S)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obj = fn()
    except ParseError as e:
        OUTCOMES[reader]["ParseError"] += 1
        names = {str(f) for f in files}
        assert e.file in names, f"ParseError names {e.file!r}, not one of the files: {e}"
        assert str(e).startswith(e.file), str(e)
        if e.line is not None:
            nlines = pathlib.Path(e.file).read_bytes().count(b"\n") + 1
            assert 1 <= e.line <= nlines, f"line {e.line} of a {nlines}-line file: {e}"
        return
    except Hang:
        OUTCOMES[reader]["hang"] += 1
        raise
    except Exception as e:  # anything else is the bug this file looks for
        OUTCOMES[reader][f"other:{type(e).__name__}"] += 1
        raise
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    OUTCOMES[reader]["valid"] += 1
    check(obj)


# ---------------------------------------------------------------- seed lines (real files)

def _real_lines(pattern: str, max_lines: int) -> list[list[str]]:
    from conftest import DATA

    out = []
    for f in sorted(DATA.glob(pattern)):
        with open(f, encoding="utf-8", errors="replace", newline="") as fh:
            lines = [fh.readline() for _ in range(max_lines)]
        lines = [ln.rstrip("\n") for ln in lines if ln]
        if lines:
            out.append(lines)
    return out


# ---------------------------------------------------------------- mutations

_NUM_TOKEN = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?")
HOSTILE_NUMBERS = ["1e999", "1D+400", "-1e999", "1e99999999", "1e-400", "0e99999999", "nan",
                   "NaN", "inf", "-inf", "Infinity", "1" + "0" * 5000, "9" * 400, "1e30", "1e300",
                   "-0", "0", "-1", "+-1", "--2", "1e", ".", "1..2", "0x10", "1_000", "١٠",
                   "１２", "1e+", "3e1", "0.0000000000000000000000001", "-1.5", "1D-3",
                   "1.7976931348623157e308", "2.2250738585072014e-308", "4.9e-324"]
HOSTILE_CHARS = ["\x00", "\x01", "\x1b", "\x1c", "\x1d", "\x1e", "\x1f", "\x7f", "\x85", "\u2028",
                 "\u2029", "\u200f", "\u200b", "\ufeff", "\xa0", "\u3000", "\ufffd", "\v", "\f",
                 "\r", "\t", "é", "٣", "\U0001F600", "\ud800"]


@st.composite
def mutated_line(draw, line: str) -> str:
    toks = line.split(" ")
    kind = draw(st.sampled_from(["truncate", "fortran", "hostile_number", "sign", "char",
                                 "drop_column", "extra_column", "long", "random_text", "same"]))
    nums = [i for i, t in enumerate(toks) if _NUM_TOKEN.fullmatch(t)]
    if kind in ("truncate", "fortran", "hostile_number", "sign") and nums:
        i = draw(st.sampled_from(nums))
        t = toks[i]
        if kind == "truncate":
            toks[i] = t[:draw(st.integers(0, max(0, len(t) - 1)))]
        elif kind == "fortran":
            toks[i] = (t.replace("e", "D").replace("E", "D") if "e" in t.lower()
                       else t + draw(st.sampled_from(["D0", "D+400", "d-400", "D", "D+3"])))
        elif kind == "hostile_number":
            toks[i] = draw(st.sampled_from(HOSTILE_NUMBERS))
        else:
            toks[i] = draw(st.sampled_from(["-", "+", "+-", "-+", "--"])) + t.lstrip("+-")
    elif kind == "char":
        s = " ".join(toks)
        pos = draw(st.integers(0, len(s)))
        return s[:pos] + draw(st.sampled_from(HOSTILE_CHARS)) + s[pos:]
    elif kind == "drop_column" and len(toks) > 1:
        del toks[draw(st.integers(0, len(toks) - 1))]
    elif kind == "extra_column":
        toks.insert(draw(st.integers(0, len(toks))), draw(st.sampled_from(
            ["1", "0", "2", "-f", "x", "1e999", "nan", "C", "#", "FORMAT", "INCLUDE"])))
    elif kind == "long":
        toks.append(draw(st.sampled_from(["1", "x", "1.0"])) * draw(st.sampled_from([1000, 100_000])))
    elif kind == "random_text":
        toks[draw(st.integers(0, len(toks) - 1))] = draw(st.text(max_size=12))
    return " ".join(toks)


@st.composite
def mutated_text(draw, seeds, extra_lines=()):
    """A real file's lines, some mutated, duplicated, dropped or new; hostile line endings."""
    lines = list(draw(st.sampled_from(seeds)))
    n = draw(st.integers(0, 4))
    for _ in range(n):
        op = draw(st.sampled_from(["mutate", "mutate", "mutate", "duplicate", "delete", "insert"]))
        i = draw(st.integers(0, len(lines) - 1)) if lines else 0
        if op == "mutate" and lines:
            lines[i] = draw(mutated_line(lines[i]))
        elif op == "duplicate" and lines:
            lines.insert(i, lines[i])
        elif op == "delete" and lines:
            del lines[i]
        elif op == "insert" and extra_lines:
            lines.insert(i, draw(st.sampled_from(extra_lines)))
    whole = draw(st.sampled_from(["keep", "keep", "keep", "crlf", "crcrlf", "cr", "empty",
                                  "binary", "truncate"]))
    if whole == "empty":
        return b""
    if whole == "binary":
        return draw(st.binary(min_size=1, max_size=2000))
    eol = {"crlf": "\r\n", "crcrlf": "\r\r\n", "cr": "\r"}.get(whole, "\n")
    text = eol.join(lines) + eol
    data = text.encode("utf-8", errors="surrogatepass")
    if whole == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    return data


# ---------------------------------------------------------------- validity checks

def _finite(x, what):
    assert math.isfinite(x), f"{what} = {x!r} is not finite"


def check_parfile(pf):
    for k, v in pf.params.items():
        if not (k == "TZRFRQ" and v == math.inf):
            _finite(v, k)
    for k, u in pf.uncertainties.items():
        _finite(u, f"uncertainty of {k}")
        assert u >= 0, (k, u)
    for k, (i, f) in pf.epochs.items():
        assert abs(i) < 10**7 and 0 <= f < 1, (k, i, f)
    for t in pf.noise:
        _finite(t.x, t.kind)
    for d in pf.dmoff:
        _finite(d.mjd, "DMOFF mjd")
        _finite(d.value, "DMOFF value")
    for ln in pf.lines:
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", ln.key), ln.key


def check_timfile(tim):
    assert len(tim) > 0
    f = np.asarray(tim.freq_mhz)
    assert np.all((np.isfinite(f) & (f > 0)) | (f == np.inf)), f
    assert np.all(np.isfinite(tim.mjd_frac) & (tim.mjd_frac >= 0) & (tim.mjd_frac < 1))
    assert np.all(np.isfinite(tim.error_us) & (tim.error_us > 0)), tim.error_us
    assert np.all(np.isfinite(tim.error_us_raw) & (tim.error_us_raw >= 0))
    assert np.all(np.isfinite(tim.time_offset_s))
    for fname, ln in zip(tim.file, tim.lineno):
        nlines = pathlib.Path(fname).read_bytes().count(b"\n") + 1
        assert 1 <= ln <= nlines, (fname, ln, nlines)


def check_clockfile(cf):
    assert np.all(np.isfinite(cf.mjd)) and np.all(np.diff(cf.mjd) >= 0)
    assert np.all(np.isfinite(cf.offset_s))
    assert math.isfinite(cf.badness) and cf.badness >= 0


# ---------------------------------------------------------------- the fuzz tests

@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "loop_a.tim").write_text("FORMAT 1\nINCLUDE loop_b.tim\n")
    (d / "loop_b.tim").write_text("FORMAT 1\nINCLUDE loop_a.tim\n")
    (d / "good.tim").write_text("FORMAT 1\ng1 1400.0 55000.5 1.5 pks\n")
    (d / "junk.bin").write_bytes(bytes(range(256)) * 4)
    (d / "adir").mkdir()
    return d


@pytest.fixture(scope="module")
def sites():
    return load_sites()


PAR_EXTRA = ["PSRJ J1111+1111", "F0 -1", "PB 0", "ECC 1.5", "SINI 2", "JUMP -fe L-wide 1e999 1",
             "T2EFAC -f x -2", "TNEQ -f x 400", "DMX_0001 1e999 1", "DMOFF 1e30 1", "MODE 1e999",
             "RAJ +-10:00:00", "DECJ 10:00:3e1", "# a\x1eF1 0 1", "-DMXR1_0047 1", "1e99999 1",
             "UNITS TCB", "TZRFRQ inf", "EPS1 nan", "C comment", "INCLUDE x.par"]
TIM_EXTRA = ["INCLUDE {self}", "INCLUDE loop_a.tim", "INCLUDE missing.tim", "INCLUDE adir",
             "INCLUDE junk.bin", "INCLUDE good.tim", "EFAC -1", "EFAC 0", "EQUAD -3",
             "T2EQUAD -f x 1e999", "T2EFAC -f x 0", "GLOBAL_EFAC 1e308", "TIME 1e300", "MODE 1e999",
             "SKIP", "NOSKIP", "END", "JUMP", "FORMAT 2", "PHASE 1", "INFO 1e5", "SIGMA 0",
             "ESET -1", "EFLOOR 1e999", "x 1400 1e30 1.5 pks", "x 0 55000 0 pks",
             "x 1400 55000 1.5 pks -to 1e300", "# c\u2028x 1400 55002.0 1.5 pks"]


@settings(settings.get_profile(PROFILE))
@given(data=st.data())
def test_fuzz_read_par(data, workdir):
    seeds = _PAR_SEEDS or pytest.skip("no shared par files")
    blob = data.draw(mutated_text(seeds, PAR_EXTRA))
    path = workdir / "fuzz.par"
    path.write_bytes(blob)
    _run("read_par", lambda: read_par(path), [path], check_parfile)


@settings(settings.get_profile(PROFILE))
@given(data=st.data())
def test_fuzz_read_tim(data, workdir, sites):
    seeds = _TIM_SEEDS or pytest.skip("no shared tim files")
    blob = data.draw(mutated_text(seeds, [t.replace("{self}", "fuzz.tim") for t in TIM_EXTRA]))
    path = workdir / "fuzz.tim"
    path.write_bytes(blob)
    files = [path] + [workdir / n for n in ("loop_a.tim", "loop_b.tim", "good.tim", "junk.bin",
                                            "missing.tim", "adir")]
    _run("read_tim", lambda: read_tim(path, sites=sites), files, check_timfile)


@settings(settings.get_profile(PROFILE))
@given(data=st.data())
def test_fuzz_clock_file(data, workdir):
    seeds = _CLK_SEEDS or pytest.skip("no shared clock files")
    blob = data.draw(mutated_text(seeds, ["# A B -1", "# A B nan", "50000 1e999", "1e30 0",
                                          "50000", "nan nan", "50000 0 extra"]))
    path = workdir / f"fuzz{time.monotonic_ns()}.clk"  # a new name: ClockFile caches per file
    path.write_bytes(blob)
    try:
        _run("clock", lambda: ClockFile(path), [path], check_clockfile)
    finally:
        path.unlink()


def _load_seeds():
    try:
        return (_real_lines("**/*.par", 400), _real_lines("**/*.tim", 40),
                _real_lines("clock/*.clk", 40))
    except Exception:  # no shared data: the tests skip
        return [], [], []


_PAR_SEEDS, _TIM_SEEDS, _CLK_SEEDS = _load_seeds()


# ---------------------------------------------------------------- regression tests

B = "PSRJ J0000+0000\nRAJ 10:00:00.0 1\nDECJ 10:00:00.0 1\nF0 100.0 1\nPEPOCH 55000\nDM 10.0\n"
T = "FORMAT 1\na 1400.0 55000.0 1.5 pks\nb 1400.0 55001.0 1.5 pks\n"


def _par_error(text):
    with pytest.raises(ParseError) as ei:
        parse_par(text, path="b.par")
    return str(ei.value)


@pytest.mark.parametrize("old, new, msg", [
    ("DM 10.0", "DM 1e99999999", "b.par:6: number too large for float64 '1e99999999' for DM"),
    ("F0 100.0", "F0 1e999", "b.par:4: number too large for float64 '1e999' for F0"),
    ("F0 100.0", "F0 1D+400", "b.par:4: number too large for float64 '1D+400' for F0"),
    ("DM 10.0", "DM 1e-400", "b.par:6: number too small for float64 (underflows to 0) '1e-400'"),
    ("DM 10.0", "DM 1" + "0" * 5000, "b.par:6: number longer than 200 characters"),
    ("PEPOCH 55000", "PEPOCH 1e30", "b.par:5: PEPOCH 1e30 is outside ±1e+07"),
    ("DM 10.0", "DM \u0661\u0660", "b.par:6: malformed number '\u0661\u0660' for DM"),
    ("DECJ 10:00:00.0", "DECJ +-10:00:00", "b.par:3: malformed sexagesimal '+-10:00:00'"),
    ("RAJ 10:00:00.0", "RAJ 10:00:3e1", "b.par:2: malformed sexagesimal '10:00:3e1'"),
    ("RAJ 10:00:00.0", "RAJ 10.5:00:00", "b.par:2: malformed sexagesimal '10.5:00:00'"),
    ("DM 10.0", "DM 10.0\nPSRJ J1111+1111", "b.par:7: PSRJ given twice (first on line 1)"),
    ("DM 10.0", "DM 10.0\n-DMXR1_0047 1", "b.par:7: invalid keyword '-DMXR1_0047'"),
    ("DM 10.0", "DM 10.0\n1e99999 1", "b.par:7: invalid keyword '1e99999'"),
    ("DM 10.0", "DM 10.0\n\u200fF1 0 1", "b.par:7: invalid character U+200F (RIGHT-TO-LEFT MARK)"),
    ("DM 10.0", "DM 10.0\nT2EFAC -f x -2", "b.par:7: T2EFAC -2 must be > 0"),
    ("DM 10.0", "DM 10.0\nT2EQUAD -f x 1e999", "b.par:7: number too large for float64 '1e999'"),
    ("DM 10.0", "DM 10.0\nTNEQ -f x 400", "b.par:7: TNEQ 400 (log10 s) must be within ±300"),
    ("DM 10.0", "DM 10.0\nMODE 1e999", "b.par:7: MODE must be a non-negative integer, not '1e999'"),
    ("F0 100.0", "F0 1.7976931348623157e308\nUNITS TCB",
     "b.par:4: F0 overflows float64 in the TCB -> TDB conversion"),
    ("DM 10.0", "DM 4.9e-324", "b.par:6: number too small for float64 (underflows to 0)"),
])
@pytest.mark.filterwarnings("ignore::jaxtiming.io.par.TCBConversionWarning")
def test_par_regressions(old, new, msg):
    t0 = time.perf_counter()
    assert msg in _par_error(B.replace(old, new))
    assert time.perf_counter() - t0 < 1.0  # DM 1e99999999 took 150 s and 250 MB


def test_par_line_splitting_is_tempo2s():
    # a comment stays a comment: \x1e (and \v \f \x85 U+2028) no longer end a line
    for sep in ("\x1e", "\x1c", "\x1d", "\v", "\f", "\x85", "\u2028", "\u2029"):
        pf = parse_par(B + f"# a{sep}F1 0 1\n", path="b.par")
        assert "F1" not in pf.params, repr(sep)
    # CRLF and \r\r\n endings: the same values, and line numbers counted at \n only
    for eol in ("\r\n", "\r\r\n"):
        assert parse_par(B.replace("\n", eol), path="b.par").params["DM"] == 10.0
        assert ":6:" in _par_error(B.replace("\n", eol).replace("DM 10.0", "DM x"))


def _tim(tmp_path, text, name="t.tim"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8"))
    return p


@pytest.mark.parametrize("text, msg", [
    (T.replace("55000.0", "1e30"), "t.tim:2: the MJD 1e30 is outside ±1e+07"),
    ("FORMAT 1\nTIME 1e300\n" + T[9:], "t.tim:3: TIME/-to offset 1e+300 s takes the MJD outside"),
    ("FORMAT 1\nMODE 1e999\n" + T[9:], "t.tim:2: MODE must be a small non-negative integer"),
    ("FORMAT 1\nT2EQUAD -f x 1e999\n" + T[9:], "t.tim:2: number too large for float64 '1e999'"),
    ("FORMAT 1\nEFAC -1\n" + T[9:], "t.tim:2: EFAC -1 must be > 0"),
    ("FORMAT 1\nEFAC 0\n" + T[9:], "t.tim:2: EFAC 0 must be > 0"),
    ("FORMAT 1\nT2EFAC -f x -2\n" + T[9:], "t.tim:2: T2EFAC -2 must be > 0"),
    (T.replace("1.5 pks\nb", "0 pks\nb"), "t.tim:2: TOA uncertainty 0.0 us after EFAC/EQUAD"),
    (T.replace("1400.0 55000.0", "1e999 55000.0"), "t.tim:2: number too large for float64 '1e999'"
     " for the frequency (MHz)"),
    (T.replace("1.5 pks\nb", "1e999 pks\nb"), "t.tim:2: number too large for float64 '1e999' for "
     "the TOA error (us)"),
    (T.replace("1.5 pks\nb", "1.5 pks -to 1e300\nb"), "t.tim:2: TIME/-to offset 1e+300 s"),
    (T.replace("a 1400", "a\u200f 1400"), "t.tim:2: invalid character U+200F"),
    (T.replace("55000.0", "\u0665\u0665000.0"), "t.tim:2: malformed number"),
])
def test_tim_regressions(tmp_path, text, msg):
    with pytest.raises(ParseError) as ei:
        read_tim(_tim(tmp_path, text))
    assert msg in str(ei.value)


def test_tim_line_splitting_is_tempo2s(tmp_path):
    # a comment holding U+2028 (or \x1e…) adds no TOA
    for sep in ("\u2028", "\x1e", "\x85", "\f"):
        tim = read_tim(_tim(tmp_path, T + f"# c{sep}x 1400.0 55002.0 1.5 pks\n"))
        assert len(tim) == 2, repr(sep)
    # \r\r\n endings: TOAs on lines 2 and 3, not past the end of the 3-line file
    tim = read_tim(_tim(tmp_path, T.replace("\n", "\r\r\n")))
    assert list(tim.lineno) == [2, 3]


def test_tim_include_loops_and_missing(tmp_path):
    _tim(tmp_path, "FORMAT 1\nINCLUDE b.tim\n", "a.tim")
    _tim(tmp_path, "FORMAT 1\nINCLUDE a.tim\n", "b.tim")
    with pytest.raises(ParseError, match=r"b\.tim:2: INCLUDE a\.tim would include itself"):
        read_tim(tmp_path / "a.tim")
    _tim(tmp_path, "FORMAT 1\nINCLUDE nothere.tim\n", "c.tim")
    with pytest.raises(ParseError, match=r"c\.tim:2: cannot read INCLUDE file 'nothere\.tim'"):
        read_tim(tmp_path / "c.tim")


@pytest.mark.parametrize("body, msg", [
    ("50000 1e999\n", "x.clk:2: number too large for float64 '1e999' for the clock offset (s)"),
    ("nan 0\n", "x.clk:2: malformed number 'nan' for the clock-file MJD"),
    ("1e30 0\n", "x.clk:2: MJD 1e30 is outside ±1e+07"),
    ("\u0665\u0660\u0660\u0660\u0660 0\n", "x.clk:2: malformed number"),
    ("50000\n", "x.clk:2: expected 'MJD offset_seconds'"),
])
def test_clock_regressions(tmp_path, body, msg):
    p = tmp_path / "x.clk"
    p.write_text("# UTC(XX) UTC(GPS)\n" + body, encoding="utf-8")
    with pytest.raises(ParseError) as ei:
        ClockFile(p)
    assert msg in str(ei.value)


def test_clock_negative_badness_refused(tmp_path):
    p = tmp_path / "x.clk"
    p.write_text("# UTC(XX) UTC(GPS) -1\n50000 0\n")
    with pytest.raises(ParseError, match=r"x\.clk:1: badness -1 must be >= 0"):
        ClockFile(p)


def test_clock_out_of_range_warns_with_count_and_range(tmp_path):
    """TOAs outside a clock table are not extrapolated silently: as PINT (``limits='warn'``)
    the end value is used, with a warning naming the file, its range and the TOAs outside."""
    p = tmp_path / "x.clk"
    p.write_text("# UTC(XX) UTC(GPS)\n50000 1e-6\n51000 2e-6\n")
    cf = ClockFile(p)
    with pytest.warns(UserWarning, match=r"covers MJD 50000\.00-51000\.00; 2 time\(s\) at MJD "
                      r"49000\.00-52000\.00 are outside it and use the end value"):
        v = cf.evaluate(np.array([49000.0, 50500.0, 52000.0]))
    assert v.tolist() == [1e-6, 1.5e-6, 2e-6]


def test_jump_mjd_range_with_fortran_exponent(tmp_path):
    # the reader accepted 'JUMP MJD 55000.5D0 …' but Jump.selects called float(), a bare ValueError
    pf = parse_par(B + "JUMP MJD 55000.5D0 5.5002D4 1e-6 1\n", path="b.par")
    tim = read_tim(_tim(tmp_path, T))
    assert pf.jumps[0].selects(tim).tolist() == [False, True]
