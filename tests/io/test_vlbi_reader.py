"""The VLBI parallax reader (:func:`jaxtiming.io.vlbi.read_vlbi`): the shared table, one test per
refusal, and property-based fuzzing in the style of ``tests/test_fuzz_readers.py``: random valid
files round-trip exactly; random corruptions of the real file are either read into a valid table
or refused with one ``ParseError`` line naming the file and a line of it — never another exception."""

from __future__ import annotations

import math
import os
import pathlib
from datetime import timedelta

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxtiming.errors import ParseError
from jaxtiming.io.vlbi import VlbiParallax, read_vlbi, vlbi_csv_text

SHARED = pathlib.Path(os.environ.get("JAXTIMING_SHARED", pathlib.Path(__file__).resolve().parents[3] / "shared"))
CSV = SHARED / "data" / "vlbi" / "vlbi_parallaxes.csv"
HEADER = "psr,px_mas,px_err_plus_mas,px_err_minus_mas,ref_epoch_mjd,source_label"
FUZZ = settings(max_examples=200, deadline=timedelta(seconds=3), database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def real_lines():
    if not CSV.is_file():
        pytest.skip(f"shared data not found at {CSV}")
    return CSV.read_text().splitlines()


def test_shared_table(real_lines):
    t = read_vlbi(CSV)
    assert len(t) == 17
    assert t["J1713+0747"] == VlbiParallax(0.95, 0.06, 0.05, 52275.0, "Chatterjee 2009")
    assert t["J0437-4715"].px_mas == 6.396 and t["J0437-4715"].line == 3
    assert t["J1713+0747"].error_towards(1.0) == 0.06 and t["J1713+0747"].error_towards(0.9) == 0.05


def _write(tmp_path, text, name="v.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8", errors="surrogatepass") if isinstance(text, str) else text)
    return p


@pytest.mark.parametrize("body, line, msg", [
    ("J1,0.5,-0.1,0.1,57000,x", 2, "column px_err_plus_mas: '-0.1' must be > 0"),
    ("J1,0.5,0.1,0,57000,x", 2, "column px_err_minus_mas: '0' must be > 0"),
    ("J1,0.5,1e999,0.1,57000,x", 2, "column px_err_plus_mas: '1e999' is not finite"),
    ("J1,nan,0.1,0.1,57000,x", 2, "column px_mas: 'nan' is not a number"),
    ("J1,abc,0.1,0.1,57000,x", 2, "column px_mas: 'abc' is not a number"),
    ("J1,0.5,0.1,0.1,inf,x", 2, "column ref_epoch_mjd: 'inf' is not a number"),
    ("J1,0.5,0.1,0.1,57000,x\nJ1,0.6,0.1,0.1,57000,y", 3, "pulsar J1 appears twice (first on line 2)"),
    ("J1,0.5,0.1,0.1,57000", 2, "5 fields, the header has 6 (missing column source_label)"),
    ("J1,0.5,0.1,0.1,57000,x,y", 2, "7 fields, the header has 6 (1 field(s) more than the header)"),
    ("J 1,0.5,0.1,0.1,57000,x", 2, "column psr: 'J 1' is not a pulsar name"),
    ("J1,0.5,0.1,0.1,57000,x\x00", 2, "control character"),
    ('J1,0.5,0.1,0.1,57000,"x', 2, "not a CSV line"),
])
def test_bad_lines(tmp_path, body, line, msg):
    p = _write(tmp_path, HEADER + "\n" + body + "\n")
    with pytest.raises(ParseError) as e:
        read_vlbi(p)
    assert e.value.file == str(p) and e.value.line == line
    assert str(e.value).startswith(f"{p}:{line}: ") and msg in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("text, line, msg", [
    ("psr,px_mas,px_err_plus_mas\nJ1,1,0.1\n", 1, "header has no column px_err_minus_mas"),
    ("psr,px_mas,px_mas,px_err_plus_mas,px_err_minus_mas\n", 1, "column 'px_mas' appears twice"),
    ("", None, "no header line"),
    ("# only a comment\n\n", None, "no header line"),
    (HEADER + "\n", None, "no pulsar rows"),
    (b"psr,px_mas\n\xff\xfe", 2, "not UTF-8 text"),
])
def test_bad_files(tmp_path, text, line, msg):
    p = _write(tmp_path, text)
    with pytest.raises(ParseError) as e:
        read_vlbi(p)
    assert e.value.line == line and msg in str(e.value) and str(e.value).startswith(str(p))


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(ParseError, match="cannot read"):
        read_vlbi(tmp_path / "nope.csv")


def test_comments_crlf_bom_order_and_optional_columns(tmp_path):
    text = ("\ufeff# a comment\r\npx_err_minus_mas,psr,px_err_plus_mas,px_mas,extra\r\n\r\n"
            "0.05,J1713+0747,0.06,0.95,z\r\n")
    t = read_vlbi(_write(tmp_path, text))
    assert t == {"J1713+0747": VlbiParallax(0.95, 0.06, 0.05, None, "")}
    assert t["J1713+0747"].line == 4


# ---------------------------------------------------------------- fuzzing

_name = st.builds(lambda c, ra, sign, dec: f"{c}{ra:04d}{sign}{dec:04d}", st.sampled_from("JB"), st.integers(0, 2359),
                  st.sampled_from("+-"), st.integers(0, 8959))
_pos = st.floats(min_value=1e-300, max_value=1e300, allow_nan=False, allow_infinity=False)
_any = st.floats(allow_nan=False, allow_infinity=False)
_label = st.text(st.characters(codec="ascii", exclude_categories=("Cc",)), max_size=20).map(str.strip)


@st.composite
def tables(draw):
    names = draw(st.lists(_name, min_size=1, max_size=12, unique=True))
    return {n: VlbiParallax(draw(_any), draw(_pos), draw(_pos), draw(st.none() | _any), draw(_label))
            for n in names}


@FUZZ
@given(table=tables())
def test_fuzz_valid_files_round_trip(table, tmp_path):
    back = read_vlbi(_write(tmp_path, vlbi_csv_text(table)))
    assert back == table and list(back) == list(table)


HOSTILE = ["nan", "inf", "-inf", "1e999", "-1", "0", "-0", "", "x", "1D-3", "1_0", "١", "１", ".", "1e",
           "+-1", "0x1", "\x00", "\x85", "\u2028", '"', ",", "1e-400", "J0437-4715"]


@st.composite
def corrupted(draw, lines):
    lines = list(lines)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["field", "field", "field", "drop_field", "add_field", "duplicate", "delete",
                                   "char", "truncate"]))
        toks = lines[i].split(",")
        if op == "field":
            toks[draw(st.integers(0, len(toks) - 1))] = draw(st.sampled_from(HOSTILE) | st.text(max_size=8))
            lines[i] = ",".join(toks)
        elif op == "drop_field" and len(toks) > 1:
            del toks[draw(st.integers(0, len(toks) - 1))]
            lines[i] = ",".join(toks)
        elif op == "add_field":
            toks.insert(draw(st.integers(0, len(toks))), draw(st.sampled_from(HOSTILE)))
            lines[i] = ",".join(toks)
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "delete" and len(lines) > 1:
            del lines[i]
        elif op == "char":
            pos = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:pos] + draw(st.sampled_from(["\x00", "\x1b", "\r", "\t", "\ufeff", "é", "\ud800",
                                                              "\x85", '"'])) + lines[i][pos:]
        elif op == "truncate":
            lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
    eol = draw(st.sampled_from(["\n", "\n", "\r\n", "\r"]))
    return (eol.join(lines) + eol).encode("utf-8", errors="surrogatepass")


@FUZZ
@given(data=st.data())
def test_fuzz_corruptions(data, tmp_path, real_lines):
    p = _write(tmp_path, data.draw(corrupted(real_lines)))
    try:
        t = read_vlbi(p)
    except ParseError as e:
        s = str(e)
        assert e.file == str(p) and s.startswith(str(p)) and "\n" not in s and "\r" not in s, repr(s)
        if e.line is not None:
            assert 1 <= e.line <= p.read_bytes().count(b"\n") + 1
        return
    assert t
    for name, v in t.items():
        assert name and all(math.isfinite(x) for x in (v.px_mas, v.err_plus_mas, v.err_minus_mas))
        assert v.err_plus_mas > 0 and v.err_minus_mas > 0
        assert v.ref_epoch_mjd is None or math.isfinite(v.ref_epoch_mjd)
