"""Hostile input: property-based fuzzing of the par, tim and clock-file readers, the noise-file
(NANOGrav ``PSR_noise.txt``: :func:`~jaxtiming.noise.noise_from_nanograv`,
:func:`~jaxtiming.release.read_noise_file`) and noise-dictionary (:func:`~jaxtiming.noise.noise_from_json`)
readers and the array readers (:func:`~jaxtiming.io.array_spec.read_array_toml`,
:func:`~jaxtiming.io.array_spec.pair_files`), and one regression test per bug class the fuzzing
found (jaxtiming issue 20).

Property (every reader): a mutated real file is either read into a valid object (every numeric
field finite — infinite frequency excepted, it is tempo2's spelling of frequency 0 — and TOA
uncertainties > 0) or refused with a :class:`ParseError` whose message starts with the file
name and whose line, when given, is a line of that file (the noise and array readers' messages
are also one line).  Nothing else may escape, and no
example may run longer than ``HARD_TIMEOUT_S`` (a SIGALRM, so a hang fails instead of
stalling CI) or hypothesis's ``deadline``.

The seed lines are real: taken from the par, tim, clock and noise files of ``/work/shared/data``
(the noise dictionary and the array TOML are written from them).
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
from jaxtiming.io.array_spec import pair_files, pair_release, read_array_spec, read_array_toml
from jaxtiming.io.observatory import load_sites
from jaxtiming.io.par import parse_par, read_par
from jaxtiming.io.tim import read_tim
from jaxtiming.noise import apply_white_noise, noise_from_json, noise_from_nanograv, noise_model_for, read_noise_file
from jaxtiming.toas.clock import ClockFile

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


def _run(reader: str, fn, files: list[pathlib.Path], check, one_line: bool = False):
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
        assert not one_line or "\n" not in str(e), repr(str(e))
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
    """The first ``max_lines`` lines of each shared file: the fixed reader sample for ``"par"``
    and ``"tim"`` (tests/io/reader_sample.py: the seeds do not change when a data folder is added),
    else every file matching the glob ``pattern`` under the shared data."""
    from conftest import DATA

    from .reader_sample import PAR_SAMPLE, TIM_SAMPLE, existing

    files = existing({"par": PAR_SAMPLE, "tim": TIM_SAMPLE}[pattern]) if pattern in ("par", "tim") \
        else sorted(DATA.glob(pattern))
    out = []
    for f in files:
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
    for t in pf.dm_noise:
        _finite(t.x, t.kind)
        assert t.x > 0 if t.kind == "DMEFAC" else t.x >= 0, t
    for j in pf.dmjumps:
        _finite(j.value, j.name)
        assert pf.params[j.name] == j.value
    assert pf.settings.get("DMDATA", "0").split()[0].upper() in ("0", "1", "Y", "N", "YES", "NO", "T", "F", "TRUE",
                                                                 "FALSE")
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
             "UNITS TCB", "TZRFRQ inf", "EPS1 nan", "C comment", "INCLUDE x.par",
             "DMDATA 1", "DMDATA 2", "DMDATA x", "DMEFAC -f x 0", "DMEFAC -f x 1e999", "DMEQUAD -f x -1",
             "DMEQUAD -f x 1e-4", "DMJUMP -fe L-wide 0.0002", "DMJUMP -fe L-wide 1e999 1", "DMJUMP", "DMJUMP MJD 1",
             "DMEFAC -f"]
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
        return (_real_lines("par", 400), _real_lines("tim", 40),
                _real_lines("clock/*.clk", 40))
    except Exception:  # no shared data: the tests skip
        return [], [], []


_PAR_SEEDS, _TIM_SEEDS, _CLK_SEEDS = _load_seeds()


# ---------------------------------------------------------------- noise and array readers

#: Fewer CI examples for these five readers (each is cheap, but the CI suite is near its budget);
#: the long profile runs LONG_EXAMPLES for them too.
CI_EXAMPLES_NEW = 100
settings.register_profile("jaxtiming-ci-new", max_examples=CI_EXAMPLES_NEW, **_common)
PROFILE_NEW = "jaxtiming-long" if PROFILE == "jaxtiming-long" else "jaxtiming-ci-new"

PSR = "B1855+09"


def _noise_seeds():
    try:
        from conftest import DATA

        files = sorted((DATA / "NANOGrav_9yv1").glob("*_noise.txt"))
        return _real_lines("NANOGrav_9yv1/*_noise.txt", 100), files
    except Exception:
        return [], []


_NOISE_SEEDS, _NOISE_FILES = _noise_seeds()
#: every backend (the ``-f`` value) the seed noise files name
BACKENDS = sorted({ln.split()[0].split("-", 1)[1] for seed in _NOISE_SEEDS for ln in seed
                   if ln.split() and "-" in ln.split()[0] and not ln.startswith("RN-")})


def _json_seeds():
    """A real-looking enterprise dictionary from B1855+09's (and J1909-3744's) noise file:
    enterprise's key names (``{psr}_{backend}_efac``, ``_log10_t2equad``, ``_log10_ecorr``,
    ``{psr}_red_noise_log10_A``/``_gamma``) with the file's values; ``gw_*`` the ng15 values."""
    names = {"efac-": "efac", "equad-": "log10_t2equad", "jitter_q-": "log10_ecorr"}
    red = {"RN-Amplitude": "red_noise_log10_A", "RN-spectral-index": "red_noise_gamma"}
    d = {}
    for f in _NOISE_FILES:
        psr = f.name.split("_")[0]
        if psr not in (PSR, "J1909-3744"):
            continue
        for ln in f.read_text().splitlines():
            k, v = ln.split()
            pre = next((p for p in names if k.startswith(p)), None)
            key = f"{psr}_{k[len(pre):]}_{names[pre]}" if pre else f"{psr}_{red[k]}"
            d[key] = float(v)
    if not d:
        return []
    d["gw_log10_A"], d["gw_gamma"] = -14.19, 13 / 3      # NANOGrav 15-yr, γ = 13/3 fixed
    return [json.dumps(d, indent=1).split("\n"), json.dumps(d).split("\n")]


_JSON_SEEDS = _json_seeds()


@pytest.fixture(scope="module")
def synthetic_psr(tmp_path_factory):
    """A small synthetic pulsar with a TOA on each seed backend: what :func:`noise_model_for`
    reads of a :class:`~jaxtiming.pulsar.Pulsar` with ``dm_frequency="topocentric"`` (times from
    PEPOCH, name, the tim file).  Not a loaded Pulsar: that costs ~13 s of compilation here."""
    d = tmp_path_factory.mktemp("psr")
    rows = [f"t{i} {1400.0 + 10 * i:.1f} {55000 + 7.3 * i:.6f} 1.5 pks -f {be}"
            for i, be in enumerate(2 * (BACKENDS or ["x"]))]
    (d / "p.tim").write_text("FORMAT 1\n" + "\n".join(rows) + "\n")
    tim = read_tim(d / "p.tim")
    dt = (np.asarray(tim.mjd_int) - 55000 + np.asarray(tim.mjd_frac)) * 86400.0

    class SyntheticPulsar:
        name, data = PSR, {"dt_hi": dt, "dt_lo": np.zeros_like(dt)}

        def __repr__(self):                  # short, in hypothesis's failing-example reports
            return f"SyntheticPulsar({len(dt)} TOAs)"

    SyntheticPulsar.tim = tim
    return SyntheticPulsar()


def check_noise_spec(spec, psr):
    for w in spec.white:
        _finite(w.x, f"{w.kind} -{w.flag} {w.value}")
        assert w.x > 0 if w.kind in ("T2EFAC", "TNEF") else w.x >= 0, (w.kind, w.x)
    for pl in (spec.red, spec.dm, spec.gw):
        if pl is not None:
            _finite(pl.log10_A, "log10_A")
            _finite(pl.gamma, "gamma")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # NoiseWarning: a mutated backend selects no TOA
        nm = noise_model_for(psr, spec, dm_frequency="topocentric")
    sig = nm.sigma_s()
    assert np.all(np.isfinite(sig) & (sig > 0)), sig
    assert np.all(np.isfinite(nm.phi_s2) & (nm.phi_s2 >= 0)), nm.phi_s2
    assert np.all(np.isfinite(nm.ecorr_s) & (nm.ecorr_s >= 0)), nm.ecorr_s


def check_noise_dict(n, psr):
    assert set(n) == {"efac", "equad_s", "ecorr_s", "red"}
    for be, x in n["efac"].items():
        assert math.isfinite(x) and x > 0, (be, x)
    for slot in ("equad_s", "ecorr_s"):
        for be, x in n[slot].items():
            assert math.isfinite(x) and x >= 0, (slot, be, x)
    assert n["red"] == {} or set(n["red"]) == {"log10_A", "gamma"}
    for k, x in n["red"].items():
        _finite(x, k)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # a mutated backend selects no TOA
        tim, _ = apply_white_noise(psr.tim, n)
    assert np.all(np.isfinite(tim.error_us) & (tim.error_us > 0)), tim.error_us


NOISE_EXTRA = ["efac-X 1.5", "efac-X 0", "efac-X -1", "efac-X 1e999", "efac- 1.2", "equad-X 400",
               "equad-X -400", "jitter_q-X 1e-400", "jitter_q-430_ASP -7", "RN-Amplitude 1e999",
               "RN-Amplitude -14", "RN-spectral-index nan", "RN-spectral-index 400", "bogus 1",
               "# efac-X 1", "efac-L-wide_PUPPI 1.1", "efac-X\x00 1", "efac-X 1 2", "RN-Amplitude"]


@settings(settings.get_profile(PROFILE_NEW))
@given(data=st.data())
def test_fuzz_noise_from_nanograv(data, workdir, synthetic_psr):
    seeds = _NOISE_SEEDS or pytest.skip("no shared noise files")
    path = workdir / "fuzz_noise.txt"
    path.write_bytes(data.draw(mutated_text(seeds, NOISE_EXTRA)))
    _run("noise_from_nanograv", lambda: noise_from_nanograv(path), [path],
         lambda spec: check_noise_spec(spec, synthetic_psr), one_line=True)


@settings(settings.get_profile(PROFILE_NEW))
@given(data=st.data())
def test_fuzz_read_noise_file(data, workdir, synthetic_psr):
    seeds = _NOISE_SEEDS or pytest.skip("no shared noise files")
    path = workdir / "fuzz_noise2.txt"
    path.write_bytes(data.draw(mutated_text(seeds, NOISE_EXTRA)))
    _run("read_noise_file", lambda: read_noise_file(path), [path],
         lambda n: check_noise_dict(n, synthetic_psr), one_line=True)


_JSON_VALUE = re.compile(r'(?<=": )[^,}\n]+')
_JSON_KEY = re.compile(r'"[^"\n]*"(?=: )')
JSON_HOSTILE = ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "1e-400", "1" + "0" * 5000,
                "1" + "0" * 400, "4.9e-324", "0", "-1", '"1.5"', '"nan"', "true", "null", "[1.5]",
                '{"x": 1.5}', "1.5D0", "0x10", "1_0", "+1", ".5", "400", "-400", '""']
JSON_KEY_CHARS = ["\\u0000", "\\ud800", "\\n", "\\u200f", "\x00", "\x1f", "\u200f", "é", "\U0001F600"]


@st.composite
def mutated_json(draw, seeds):
    """A real-looking noise dictionary's JSON text: values made hostile (nan/inf/overflow,
    strings, nesting, booleans), keys given control/unicode characters or duplicated, the top
    level changed, deep nesting, then hostile line endings / truncation / binary junk."""
    lines = list(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["value", "value", "key", "duplicate", "delete", "line"]))
        i = draw(st.integers(0, len(lines) - 1)) if lines else 0
        if not lines:
            break
        if op == "value":
            lines[i] = _JSON_VALUE.sub(lambda m: draw(st.sampled_from(JSON_HOSTILE)), lines[i], count=1)
        elif op == "key":
            m = _JSON_KEY.search(lines[i])
            if m:
                pos = draw(st.integers(m.start() + 1, m.end() - 1))
                lines[i] = lines[i][:pos] + draw(st.sampled_from(JSON_KEY_CHARS)) + lines[i][pos:]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "delete":
            del lines[i]
        else:
            lines[i] = draw(mutated_line(lines[i]))
    text = "\n".join(lines)
    top = draw(st.sampled_from(["keep"] * 6 + ["list", "scalar", "string", "null", "deep", "nested"]))
    text = {"list": f"[{text}]", "scalar": "1.5", "string": '"x"', "null": "null",
            "deep": "[" * 100_000 + "]" * 100_000, "nested": f'{{"{PSR}": {text}}}'}.get(top, text)
    lines = text.split("\n")
    return draw(mutated_text([lines])) if draw(st.booleans()) else text.encode("utf-8", "surrogatepass")


@settings(settings.get_profile(PROFILE_NEW))
@given(data=st.data())
def test_fuzz_noise_from_json(data, workdir, synthetic_psr):
    seeds = _JSON_SEEDS or pytest.skip("no shared noise files")
    path = workdir / "fuzz_noise.json"
    path.write_bytes(data.draw(mutated_json(seeds)))
    _run("noise_from_json", lambda: noise_from_json(path, PSR), [path],
         lambda spec: check_noise_spec(spec, synthetic_psr), one_line=True)


@pytest.fixture(scope="module")
def arraydir(workdir):
    """Files for the array TOML to name: two par/tim pairs, a directory, a link loop, a link."""
    d = workdir / "arr"
    d.mkdir()
    for n in ("a.par", "a.tim", "b.par", "b.tim"):
        (d / n).write_text("x\n")
    (d / "adir.par").mkdir()
    os.symlink("loop.par", d / "loop.par")
    os.symlink("a.par", d / "link.par")
    return d


TOML_SEED = ['[[pulsar]]', 'par = "a.par"', 'tim = "a.tim"', '', '[[pulsar]]', 'par = "b.par"',
             'tim = "b.tim"']
TOML_VALUES = ['"missing.par"', '"adir.par"', '"loop.par"', '"link.par"', '"a.par"', '"b.tim"', '""',
               '"\\u0000"', '"a.par\\u0000x"', '"' + "x" * 5000 + '"', '"/"', '"."', '"../arr/a.par"',
               "5", "1e999", "nan", "inf", "true", '["a.par"]', '{x = 1}', "2026-01-01", '"é.par"',
               "'a.par'", '"""a.par"""', '"\\ud800"']
TOML_KEYS = ["par", "tim", "PAR", "parr", "noise", '"par"', "par.x", "pulsar", ""]
TOML_EXTRA = ["[pulsar]", "pulsar = 1", 'pulsar = "x"', "pulsar = []", "[[pulsars]]", "title = 'x'",
              "[[pulsar]]", 'par = "a.par"', "[[pulsar.sub]]", "x = [" * 50, "[" * 2000]


@st.composite
def mutated_toml(draw):
    lines = list(TOML_SEED)
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["value", "value", "key", "line", "duplicate", "delete", "insert"]))
        i = draw(st.integers(0, len(lines) - 1)) if lines else 0
        if not lines:
            break
        k, eq, v = lines[i].partition(" = ")
        if op == "value" and eq:
            lines[i] = k + eq + draw(st.sampled_from(TOML_VALUES))
        elif op == "key" and eq:
            lines[i] = draw(st.sampled_from(TOML_KEYS)) + eq + v
        elif op == "line":
            lines[i] = draw(mutated_line(lines[i]))
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "delete":
            del lines[i]
        elif op == "insert":
            lines.insert(i, draw(st.sampled_from(TOML_EXTRA)))
    return draw(mutated_text([lines]))


def check_array(pairs):
    assert isinstance(pairs, list) and pairs
    for par, tim in pairs:
        assert isinstance(par, str) and isinstance(tim, str) and os.path.isfile(par) and os.path.isfile(tim)
    for col in (0, 1):
        real = [os.path.realpath(p[col]) for p in pairs]
        assert len(set(real)) == len(real), real


@settings(settings.get_profile(PROFILE_NEW))
@given(data=st.data())
def test_fuzz_read_array_toml(data, arraydir):
    path = arraydir / "fuzz.toml"
    path.write_bytes(data.draw(mutated_toml()))
    _run("read_array_toml", lambda: read_array_toml(path), [path], check_array, one_line=True)


DIR_STEMS = ["B1855+09", "B1855+09_NANOGrav_9yv1", "J1909-3744", "x", "", ".x", "a b", "é", "\u200f",
             "x\ny", "x\x01", "-", "PSR"]
#: what one stem contributes: mostly a good pair, else an unpaired, doubled or odd file
DIR_PATTERNS = {"pair": [".par", ".tim"], "gls": [".gls.par", ".tim"], "par": [".par"], "tim": [".tim"],
                "two_par": [".par", ".gls.par", ".tim"], "two_tim": [".par", ".tim", ".x.tim"],
                "t2": [".gls.par", ".gls.t2.par", ".tim"],
                "other": [".PAR", ".par.bak", "_noise.txt", ".tim~"]}


def _make_entry(d, name, kind):
    if not name or name in (".", "..") or (d / name).exists() or (d / name).is_symlink():
        return
    if kind == "file":
        (d / name).write_text("x\n")
    elif kind == "dir":
        (d / name).mkdir()
    elif kind == "broken":
        os.symlink("nothere", d / name)
    elif kind == "loop":
        os.symlink(name, d / name)
    else:                                    # a link to a regular file: a candidate like a file
        (d / "targets" / name).write_text("x\n")
        os.symlink(pathlib.Path("targets") / name, d / name)


@settings(settings.get_profile(PROFILE_NEW))
@given(entries=st.lists(st.tuples(st.sampled_from(DIR_STEMS),
                                  st.sampled_from(["pair"] * 8 + ["gls"] * 3 + list(DIR_PATTERNS)),
                                  st.sampled_from(["file"] * 30 + ["dir", "broken", "loop", "link"])),
                        max_size=6))
def test_fuzz_pair_files(entries, tmp_path_factory):
    """A directory of mutated file names: duplicates, unpaired files, ambiguous stems, dot files,
    directories and links named *.par/*.tim."""
    d = tmp_path_factory.mktemp("pairs", numbered=True)
    (d / "targets").mkdir()                  # no suffix: not a candidate
    for stem, pattern, kind in entries:
        for j, suf in enumerate(DIR_PATTERNS[pattern]):
            _make_entry(d, stem + suf, kind if j == 0 else "file")

    def check(rows):
        # a tempo2 alternate left out is named in the one-line report (ParChoiceWarning)
        found = pair_release(d)
        alt = [p for v in found.alternates.values() for p in v]
        assert all((p.name if p.name.isprintable() else repr(p.name)) in found.report() for p in alt)
        got = [p for _, p, t in rows] + [t for _, p, t in rows] + alt
        want = [f for f in d.iterdir() if f.suffix in (".par", ".tim")]
        assert sorted(got) == sorted(want), (got, want)
        assert all(s == p.name.split(".", 1)[0] == t.name.split(".", 1)[0] for s, p, t in rows)
        assert [s for s, _, _ in rows] == sorted({s for s, _, _ in rows})
        assert read_array_spec(d) == [(str(p), str(t)) for _, p, t in rows]

    try:
        _run("pair_files", lambda: pair_files(d), [d], check, one_line=True)
    finally:
        import shutil

        shutil.rmtree(d)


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


# ---------------------------------------------------------------- regressions: noise and array readers

N = "efac-A 1.5\nequad-A -6\njitter_q-A -7\nRN-Amplitude -14\nRN-spectral-index 4.3\n"
NOISE_READERS = [noise_from_nanograv, read_noise_file]


def _noise_error(tmp_path, reader, data: bytes):
    p = tmp_path / "n.txt"
    p.write_bytes(data)
    with pytest.raises(ParseError) as ei:
        reader(p)
    assert "\n" not in str(ei.value)
    return str(ei.value)


@pytest.mark.parametrize("reader", NOISE_READERS, ids=lambda r: r.__name__)
@pytest.mark.parametrize("old, new, msg", [
    # float() accepted nan/inf (NoiseError, not ParseError), '١.5' (Arabic-Indic digits) and '1_5'
    ("efac-A 1.5", "efac-A nan", "n.txt:1: efac-A: malformed number 'nan'"),
    ("efac-A 1.5", "efac-A -inf", "n.txt:1: efac-A: malformed number '-inf'"),
    ("efac-A 1.5", "efac-A \u0661.5", "n.txt:1: efac-A: malformed number"),
    ("efac-A 1.5", "efac-A 1_5", "n.txt:1: efac-A: malformed number '1_5'"),
    ("equad-A -6", "equad-A 1e999", "n.txt:2: equad-A: number too large for float64 '1e999'"),
    ("equad-A -6", "equad-A -6" + "0" * 300, "n.txt:2: equad-A: number longer than 200 characters"),
    # 10.0**400: OverflowError; 10.0**-400: silently 0
    ("equad-A -6", "equad-A 400", "n.txt:2: equad-A = 400 is outside [-300, 0]"),
    ("jitter_q-A -7", "jitter_q-A -400", "n.txt:3: jitter_q-A = -400 is outside [-300, 0]"),
    # read_noise_file accepted EFAC 0 and < 0 (σ = 0 or negative)
    ("efac-A 1.5", "efac-A 0", "n.txt:1: efac-A = 0 is outside [0.001, 1000]"),
    ("efac-A 1.5", "efac-A -1", "n.txt:1: efac-A = -1 is outside [0.001, 1000]"),
    ("RN-spectral-index 4.3", "RN-spectral-index 1e30", "n.txt:5: RN-spectral-index = 1e+30 is outside"),
    ("RN-Amplitude -14", "RN-Amplitude 300", "n.txt:4: RN-Amplitude = 300 is outside [-30, -5]"),
    # a key twice: read_noise_file kept the last, noise_from_nanograv applied both
    ("RN-spectral-index 4.3", "RN-spectral-index 4.3\nefac-A 1.2", "n.txt:6: efac-A given twice (first on line 1)"),
    ("efac-A 1.5", "efac- 1.5", "n.txt:1: efac- names no backend"),
    # one red-noise line: read_noise_file returned half a power law, noise_from_nanograv a NoiseError
    ("RN-spectral-index 4.3\n", "", "n.txt:4: RN-Amplitude without RN-spectral-index"),
    ("efac-A 1.5", "efac-A\u200f 1.5", "n.txt:1: invalid character U+200F (RIGHT-TO-LEFT MARK)"),
    ("efac-A 1.5", "efac-A 1.5 2", "n.txt:1: expected 'key value', got 'efac-A 1.5 2'"),  # control: was right
    ("efac-A 1.5", "efac-A 1.5 " + "x" * 100_000, "n.txt:1: expected 'key value', got 'efac-A 1.5 xxx"),
])
def test_noise_file_regressions(tmp_path, reader, old, new, msg):
    e = _noise_error(tmp_path, reader, N.replace(old, new).encode("utf-8"))
    assert msg in e and len(e) < len(str(tmp_path)) + 200, e     # a long line is quoted short


@pytest.mark.parametrize("reader", NOISE_READERS, ids=lambda r: r.__name__)
def test_noise_file_bytes_and_line_splitting(tmp_path, reader):
    # a non-UTF-8 byte was a UnicodeDecodeError
    assert "n.txt:2: invalid character U+FFFD (undecodable byte)" in _noise_error(
        tmp_path, reader, b"efac-A 1.5\nequad-A \xff-6\n")
    # splitlines() split at \x1c, \x85, U+2028…: a comment hid a live line, and line numbers drifted
    p = tmp_path / "n.txt"
    p.write_bytes((N + "# c\x1cefac-B 2\n# d\u2028efac-C 2\n").encode("utf-8"))
    bes = ({w.value for w in reader(p).white} if reader is noise_from_nanograv else set(reader(p)["efac"]))
    assert bes == {"A"}
    def values(path):
        r = reader(path)
        return [(w.kind, w.value, w.x) for w in r.white] if reader is noise_from_nanograv else r

    p.write_bytes(N.encode())
    crlf = tmp_path / "crlf.txt"
    crlf.write_bytes(N.replace("\n", "\r\n").encode())       # CRLF: the same values
    assert values(crlf) == values(p)
    assert "n.txt:3:" in _noise_error(tmp_path, reader, N.replace("\n", "\r\n").replace("-7", "x").encode())


def test_noise_readers_agree(shared_data):
    """read_noise_file is noise_from_nanograv in dicts: the same values for every release file
    (EQUAD/ECORR 10**x s through µs and back: ×1e6, the inexact 1e-6, ×1e-6, three roundings
    of ≤ 2**-53 each: ≤ 3.4e-16 relative, so 4e-16)."""
    for f in sorted((shared_data / "NANOGrav_9yv1").glob("*_noise.txt")):
        spec, n = noise_from_nanograv(f), read_noise_file(f)
        raw = dict(ln.split() for ln in f.read_text().splitlines())
        for w in spec.white:
            slot, pre = {"T2EFAC": ("efac", "efac-"), "T2EQUAD": ("equad_s", "equad-"),
                         "ECORR": ("ecorr_s", "jitter_q-")}[w.kind]
            want = float(raw[pre + w.value]) if slot == "efac" else 10 ** float(raw[pre + w.value])
            assert n[slot][w.value] == pytest.approx(want, rel=4e-16, abs=0)
        assert sum(map(len, (n["efac"], n["equad_s"], n["ecorr_s"]))) == len(spec.white)


J = {f"{PSR}_A_efac": 1.5, f"{PSR}_A_log10_t2equad": -6.0, f"{PSR}_red_noise_log10_A": -14.0,
     f"{PSR}_red_noise_gamma": 4.3}


def _json_text(**over):
    return "{" + ", ".join(f'"{k}": {over.get(k.split(PSR + "_")[-1], json.dumps(v))}'
                           for k, v in J.items()) + "}"


@pytest.mark.parametrize("text, msg", [
    # json accepted NaN/Infinity and 1e999 (inf): a NoiseError, not a ParseError
    (_json_text(A_efac="NaN"), "n.json: NaN is not a number (JSON has no NaN/Infinity)"),
    (_json_text(A_efac="-Infinity"), "n.json: -Infinity is not a number"),
    (_json_text(A_efac="1e999"), "n.json: number too large for float64 '1e999' for ['B1855+09_A_efac']"),
    # a 5000-digit integer: ValueError (Python's int-digit limit); 10.0**400: OverflowError
    (_json_text(A_efac="1" + "0" * 5000), "n.json: number longer than 200 characters"),
    (_json_text(A_log10_t2equad="400"), "n.json: ['B1855+09_A_log10_t2equad'] = 400 is outside [-300, 0]"),
    (_json_text(A_efac="0"), "n.json: ['B1855+09_A_efac'] = 0 is outside [0.001, 1000]"),
    # strings, booleans, lists, null where numbers belong: accepted ("1.5", true = 1) or TypeError
    (_json_text(A_efac='"1.5"'), "n.json: ['B1855+09_A_efac']: expected a number, got str"),
    (_json_text(A_efac="true"), "n.json: ['B1855+09_A_efac']: expected a number, got bool"),
    (_json_text(A_efac="[1.5]"), "n.json: ['B1855+09_A_efac']: expected a number, got list"),
    (_json_text(A_efac="null"), "n.json: ['B1855+09_A_efac']: expected a number, got NoneType"),
    # a key twice: the last one won silently
    (_json_text()[:-1] + f', "{PSR}_A_efac": 2.0}}', "n.json: key 'B1855+09_A_efac' given twice"),
    # not an object at the top: AttributeError; deep nesting: RecursionError; bytes: UnicodeDecodeError
    (f"[{_json_text()}]", "n.json: expected a JSON object of 'key: value', not a list"),
    ("[" * 100_000 + "]" * 100_000, "n.json: not JSON: nested too deeply"),
    (b'{"x": 1,\n"\xff": 2}', "n.json:2: not UTF-8 (byte 10)"),
    # half a power law: NoiseError, not a ParseError
    (_json_text().replace(f', "{PSR}_red_noise_gamma": 4.3', ""), "n.json: B1855+09 red_noise needs both"),
])
def test_noise_json_regressions(tmp_path, text, msg):
    p = tmp_path / "n.json"
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    with pytest.raises(ParseError) as ei:
        noise_from_json(p, PSR)
    assert msg in str(ei.value) and "\n" not in str(ei.value)


def test_noise_json_dict_source():
    spec = noise_from_json(dict(J), PSR)                       # the seed itself reads
    assert [(w.kind, w.value, w.x) for w in spec.white][0] == ("T2EFAC", "A", 1.5)
    with pytest.raises(ParseError, match=r"^noise dictionary\['B1855\+09_A_efac'\]: nan is not finite"):
        noise_from_json({**J, f"{PSR}_A_efac": math.nan}, PSR)
    with pytest.raises(ParseError, match=r"expected a number, got str"):
        noise_from_json({**J, f"{PSR}_A_efac": "1.5"}, PSR)


@pytest.fixture
def arr(tmp_path):
    for n in ("a.par", "a.tim", "b.par", "b.tim"):
        (tmp_path / n).write_text("x\n")
    return tmp_path


GOOD_TOML = '[[pulsar]]\npar = "a.par"\ntim = "a.tim"\n'


@pytest.mark.parametrize("text, msg", [
    (b"\x80", "x.toml:1: not UTF-8 (byte 0)"),                      # was UnicodeDecodeError
    ('x = ' + "[\n" * 100_000, "x.toml: not valid TOML: nested too deeply"),  # was RecursionError
    ('[[pulsar]]\npar = \n', "x.toml:2: not valid TOML: Invalid value"),     # the line now given
    ('[[pulsar]]\npar = "a\\u0000.par"\ntim = "a.tim"\n',          # was ValueError (null byte)
     "x.toml: [[pulsar]] number 1: par must be a file path (a non-empty string), not 'a\\x00.par'"),
    ('[[pulsar]]\npar = 5\ntim = "a.tim"\n', "par must be a file path (a non-empty string), not 5"),
    ('[[pulsar]]\npar = ""\ntim = "a.tim"\n', "par must be a file path (a non-empty string), not ''"),
    (f'[[pulsar]]\npar = "{"x" * 4000}"\ntim = "a.tim"\n',          # was OSError (name too long)
     "File name too long"),
    ('[[pulsar]]\npar = "a.par"\ntim = "a.tim"\n ' + "1.0" * 100_000,  # tomllib: 19 s (quadratic)
     "x.toml:4: line longer than 5000 characters"),
    (GOOD_TOML + GOOD_TOML, "x.toml: [[pulsar]] number 2: par file"),   # listed twice: was accepted
    ('title = "x"\n' + GOOD_TOML, "x.toml: unknown top-level key(s) 'title'"),  # was ignored
])
def test_array_toml_regressions(arr, text, msg):
    p = arr / "x.toml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    with pytest.raises(ParseError) as ei:
        read_array_toml(p)
    assert msg in str(ei.value) and "\n" not in str(ei.value)


@pytest.mark.parametrize("make, msg", [
    (lambda d: (d / "c.par").mkdir(), "c.par is not a regular file"),       # was left out silently
    (lambda d: os.symlink("nothere", d / "c.tim"), "c.tim is not a regular file"),
    (lambda d: [(d / n).write_text("x") for n in (".c.par", ".c.tim")], ".c.par has no stem"),  # stem ''
    (lambda d: (d / "x\ny.par").write_text("x"), "'x\\ny.par' has no tim file"),  # one line
])
def test_pair_files_regressions(arr, make, msg):
    make(arr)
    with pytest.raises(ParseError) as ei:
        pair_files(arr)
    assert msg in str(ei.value) and "\n" not in str(ei.value)


@pytest.mark.parametrize("extra, msg", [
    # int(inf) was an OverflowError; 2.5 modes were silently 2; nan/inf NoiseErrors, not ParseErrors
    ("TNRedAmp -13\nTNRedGam 4\nTNRedC 1e999\n", "b.par:9: number too large for float64 '1e999' for TNRedC"),
    ("TNRedAmp -13\nTNRedGam 4\nTNRedC 2.5\n", "b.par:9: TNRedC must be a positive integer"),
    ("TNRedAmp nan\nTNRedGam 4\n", "b.par:7: malformed number 'nan' for TNRedAmp"),
    ("RNAMP inf\nRNIDX -4\n", "b.par:7: malformed number 'inf' for RNAMP"),
    ("T2ECORR -f x 1e999\n", "b.par:7: number too large for float64 '1e999' for T2ECORR"),
])
@pytest.mark.filterwarnings("ignore::UserWarning")
def test_noise_from_par_regressions(extra, msg):
    from jaxtiming.noise import noise_from_par

    with pytest.raises(ParseError) as ei:
        noise_from_par(parse_par(B + extra, path="b.par"))
    assert msg in str(ei.value)


_DECIMAL = st.builds(
    lambda sign, ip, fp, dot, exp: sign + ip + ("." + fp if dot else "") + exp,
    st.sampled_from(["", "+", "-"]), st.text("0123456789", min_size=1, max_size=25),
    st.text("0123456789", max_size=25), st.booleans(),
    st.one_of(st.just(""), st.builds(lambda e, k: e + str(k), st.sampled_from("eEdD"),
                                     st.integers(-330, 330))))


@settings(max_examples=2000, **_common)
@given(_DECIMAL)
def test_parse_float_fast_path_is_the_exact_rounding(tok):
    """``parse_float``'s fast path (Python's correctly rounded ``float``) gives the float64
    rounding of ``parse_number``'s exact Fraction, bit for bit, or the same error, for decimal
    strings of every shape (signs, D exponents, up to 50 digits, magnitudes past both ends of
    the float64 range, where the exact path decides)."""
    from jaxtiming.io.par import parse_float, parse_number

    try:
        want = float(parse_number(tok, "x"))
    except ParseError as e:
        with pytest.raises(ParseError) as got:
            parse_float(tok, "x")
        assert str(got.value) == str(e)
        return
    got = parse_float(tok, "x")
    assert got == want and np.signbit(got) == np.signbit(want), (tok, got, want)


# ---------------------------------------------------------------- wideband DM measurements

_WB_SEEDS = _real_lines("NANOGrav_12yv4/wideband/tim/J1713+0747_NANOGrav_12yv4.wb.tim", 12)
WB_EXTRA = ["x 1400 55000 1.5 ao -pp_dm 15.99 -pp_dme 0.001 -fe L-wide", "x 1400 55000 1.5 ao -pp_dm 15.99",
            "x 1400 55000 1.5 ao -pp_dme 0.001", "x 1400 55000 1.5 ao -pp_dm nan -pp_dme 0.001",
            "x 1400 55000 1.5 ao -pp_dm 1e999 -pp_dme 0.001", "x 1400 55000 1.5 ao -pp_dm 15 -pp_dme 0",
            "x 1400 55000 1.5 ao -pp_dm 15 -pp_dme -1", "x 1400 55000 1.5 ao -pp_dm -pp_dme 0.001"]


@settings(settings.get_profile(PROFILE))
@given(data=st.data())
def test_fuzz_wideband_dm(data, workdir, sites):
    """The wideband reader (:func:`jaxtiming.io.tim.wideband_dm`) on mutated wideband tim files:
    finite DMs with positive uncertainties for every TOA, None (no ``-pp_dm`` at all), or a
    ParseError naming the file and a line of it."""
    from jaxtiming.io.tim import wideband_dm

    seeds = _WB_SEEDS or pytest.skip("no shared wideband tim file")
    blob = data.draw(mutated_text(seeds, WB_EXTRA))
    path = workdir / "fuzz_wb.tim"
    path.write_bytes(blob)

    def check(out):
        tim, dm = out
        if dm is None:
            assert not any("pp_dm" in f for f in tim.flags)
            return
        assert dm[0].shape == dm[1].shape == (len(tim),)
        assert np.all(np.isfinite(dm[0])) and np.all(np.isfinite(dm[1]) & (dm[1] > 0))

    def read():
        tim = read_tim(path, sites=sites)
        return tim, wideband_dm(tim)

    _run("wideband_dm", read, [path], check, one_line=True)
