"""tempo2 FORMAT 1 tim files: every shared file, precision, commands, errors, round trips."""

import math
from fractions import Fraction

import numpy as np
import pytest

from conftest import DATA, PINT_REF
from jaxtiming.errors import ParseError
from jaxtiming.io.tim import read_tim, write_tim

from .reader_sample import TIM_SAMPLE, every_shared, sample_params

#: the fixed sample read file by file in the default run (tests/io/reader_sample.py says why these)
TIMS = sample_params(TIM_SAMPLE)
PRINCETON = DATA / "examples_small" / "pint_NGC6440E_princeton" / "NGC6440E.tim"
LEGACY = DATA / "J0437-4715_IPTADR2" / "tims" / "J0437-4715_ppta_legacy.tim"


def _write(tmp_path, text, name="t.tim"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _bad(tmp_path, text, name="bad.tim"):
    p = _write(tmp_path, text, name)
    with pytest.raises(ParseError) as exc:
        read_tim(p)
    assert str(p) in str(exc.value)
    return exc.value


def _exact(tim, i):
    return Fraction(int(tim.mjd_int[i])) + Fraction(float(tim.mjd_frac[i]))


def _check_parses(path):
    if path == PRINCETON:
        with pytest.raises(ParseError, match="Princeton/Parkes fixed-column TOA format is "
                           "not supported, convert with tempo2 -gr transform or PINT"):
            read_tim(path)
        return
    t = read_tim(path)
    n = len(t)
    assert n > 0 and t.ntoa == n
    for a in (t.names, t.freq_mhz, t.mjd_int, t.mjd_frac, t.error_us, t.error_us_raw, t.site,
              t.lineno, t.file, t.time_offset_s):
        assert a.shape == (n,)
    assert len(t.flags) == n and all(isinstance(f, dict) for f in t.flags)
    assert t.mjd_int.dtype == np.int64 and t.mjd_frac.dtype == np.float64
    assert ((t.mjd_frac >= 0) & (t.mjd_frac < 1)).all() and (t.error_us > 0).all()


@pytest.mark.parametrize("path", TIMS)
def test_sample_tim_parses(path, shared_data):
    _check_parses(path)


@pytest.mark.slow
def test_every_shared_tim_parses(shared_data):
    """test_sample_tim_parses on every shared tim file (their number grows with the data); one
    failure report naming each file that failed."""
    failed = []
    for path in every_shared("tim"):
        try:
            _check_parses(path)
        except Exception as e:  # noqa: BLE001 - collected, reported below
            failed.append(f"{path.relative_to(DATA)}: {type(e).__name__}: {e}")
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("path, n, lo, hi", [
    (LEGACY, 2847, 50191.0, 53819.23), (PINT_REF / "J0437_like.tim", 2847, 50191.0, 53819.2),
    (PINT_REF / "J1713_like.tim", 392, 49421.9, 54546.8)])
def test_toa_counts_and_span(path, n, lo, hi, shared_data):
    t = read_tim(path)
    assert len(t) == n
    assert t.mjd.min() == pytest.approx(lo, abs=0.01) and t.mjd.max() == pytest.approx(hi, abs=0.01)


def test_mjd_keeps_all_float64_digits(shared_data):
    """20+ digit MJDs: int + frac is within 1e-17 day of the exact decimal string."""
    for path in (DATA / "examples_small" / "tempo2_test1_test2" / "test2.tim", LEGACY):
        t = read_tim(path)
        lines = path.read_text().splitlines()
        for i in range(len(t)):
            s = lines[t.lineno[i] - 1].split()[2]
            assert abs(_exact(t, i) - Fraction(s)) < Fraction(1, 10**16), s
    assert len("56000.78912398509389208687235") > 25


def test_mjds_agree_with_pint(shared_data):
    """Against PINT's own split of the same TOAs (float64 int + frac)."""
    z = np.load(PINT_REF / "J0437_like_toas.npz")
    t = read_tim(PINT_REF / "J0437_like.tim")
    d = (t.mjd_int - z["mjd_utc_int"]) + (t.mjd_frac - z["mjd_utc_frac"])
    # on the two leap-second days PINT's astropy UTC MJD divides by 86401 s, the tim file
    # (tempo's convention) by 86400 s: those two TOAs differ by frac seconds
    leap = np.isin(t.mjd_int, [50629, 53735])
    assert leap.sum() == 2 and np.abs(d[~leap]).max() < 1e-14


def test_include_relative_paths(shared_data):
    t = read_tim(DATA / "J0437-4715_IPTADR2" / "J0437-4715.IPTADR2.tim")
    assert len(t) == 2455 + 2847
    assert {f.rsplit("/", 1)[-1] for f in t.file} == {"J0437-4715_dr1dr2.tim",
                                                       "J0437-4715_ppta_legacy.tim"}
    assert set(t.site) == {"pks"} and t.flags[0]["group"] == "PDFB_20CM"


def test_t2efac_t2equad_as_tempo2(shared_data):
    t = read_tim(DATA / "J0437-4715_PPTA_DR1E" / "J0437-4715.tim")
    i = 0  # -g 20cm_fptm: T2EFAC 0.650432, no T2EQUAD
    assert t.error_us[i] == pytest.approx(t.error_us_raw[i] * 0.650432, rel=1e-15)
    k = next(j for j, f in enumerate(t.flags) if f.get("g") == "20cm_s21")
    assert t.error_us[k] == pytest.approx(1.11 * math.hypot(t.error_us_raw[k], 0.05), rel=1e-15)


def test_commands(tmp_path):
    _write(tmp_path, "FORMAT 1\nEFAC 3\ninc 1400 50010 1.0 pks -be X\n", "inc.tim")
    p = _write(tmp_path, (
        "FORMAT 1\nMODE 1\nC a comment\n# another\n\n"
        "a 1400 50000.1 1.0 pks -be X\n"
        "EQUAD 2\nEFAC 2\n"
        "b 1400 50000.2 1.0 pks -be Y\n"
        "TIME 43200\n"
        "c 0 50000.7 1.0 pks\n"
        "TIME -43200\nSKIP\nEFAC 100\nskipped 1400 50000.3 1 pks\nNOSKIP\n"
        "JUMP\nd 1400 50000.4 1.0 7\nJUMP\ne 1400 50000.5 1.0 pks\nJUMP\nf 1400 50000.6 1 pks\n"
        "JUMP\nINCLUDE inc.tim\n"
        "T2EQUAD -be X 3\nT2EFAC -be X 2\nINFO 5\ng 1400 50000.8 1.0 @\nEND\n"
        "never 1400 50000.9 1.0 pks\n"))
    t = read_tim(p)
    assert list(t.names) == ["a", "b", "c", "d", "e", "f", "inc", "g"]
    assert t.mode == 1 and t.skipped == 1
    assert t.error_us[1] == pytest.approx(2 * math.sqrt(1 + 4))         # EQUAD before EFAC
    assert t.error_us[0] == pytest.approx(2 * math.hypot(1, 3))          # T2 rules: any line
    assert t.error_us[6] == pytest.approx(2 * math.hypot(3 * 1.0, 3))    # INCLUDE: fresh EFAC 3
    assert t.error_us_raw.tolist() == [1.0] * 8
    assert t.freq_mhz[2] == math.inf
    assert (t.mjd_int[2], t.mjd_frac[2]) == (50001, pytest.approx(0.2, abs=1e-15))
    assert t.time_offset_s.tolist() == [0, 0, 43200, 0, 0, 0, 0, 0]
    assert [f.get("tim_jump") for f in t.flags] == [None, None, None, "1", None, "2", None, None]
    assert t.flags[7] == {"i": "5"} and t.site[3] == "pks" and t.site[7] == "@"
    assert t.file[6].endswith("inc.tim") and t.lineno[6] == 3


def test_filters_and_deleted(tmp_path):
    t = read_tim(_write(tmp_path, "FORMAT 1\nFMAX 2000\na 1400 50000 1 pks\nb 3000 50000 1 pks\n"
                                  "I c 1400 50000 1 pks\nEMAX 5\nSIGMA 6\nd 1400 50000 1 pks\n"))
    assert list(t.names) == ["a"] and t.deleted == 3


def test_oddities_warned_once(tmp_path):
    p = _write(tmp_path, "FORMAT 1\nCAL 1400 50000 1 pks\nCOMMENTED 1 2 3 4\n"
                         "a 1400 50000 1 pks -x 1 -x 2\n")
    with pytest.warns(UserWarning) as rec:
        t = read_tim(p)
    assert len(rec) == 2 and "'C'" in str(rec[0].message) and ":2" in str(rec[0].message)
    assert "repeated flag" in str(rec[1].message) and t.flags[0] == {"x": "1"}
    # each repeat is one entry of the warning's list of places
    with pytest.warns(UserWarning, match="repeated flag") as rec:
        t = read_tim(_write(tmp_path, "FORMAT 1\na 1400 50000 1 pks -x 1 -y 2 -x 3 -y 4 -x 5\n"))
    assert t.flags[0] == {"x": "1", "y": "2"} and str(rec[0].message).count("t.tim:2") == 3, str(rec[0].message)


def test_round_trip(tmp_path, shared_data):
    for path in (LEGACY, DATA / "examples_small" / "tempo2_test1_test2" / "test2.tim"):
        t = read_tim(path)
        write_tim(t, tmp_path / "o.tim")
        b = read_tim(tmp_path / "o.tim")
        np.testing.assert_array_equal(b.mjd_int, t.mjd_int)
        assert max(abs(_exact(b, i) - _exact(t, i)) for i in range(len(t))) < 1e-15
        np.testing.assert_array_equal(b.mjd_frac, t.mjd_frac)
        for a in ("freq_mhz", "error_us", "site", "names"):
            np.testing.assert_array_equal(getattr(b, a), getattr(t, a))
        assert b.flags == t.flags
        line = (tmp_path / "o.tim").read_text().splitlines()[1].split()[2]
        assert len(line.split(".")[1]) >= 19


def test_write_with_new_arrays(tmp_path):
    t = read_tim(_write(tmp_path, "FORMAT 1\na 0 50000.5 1 pks -x 1\nb 1400 50001.25 2 ao\n"))
    write_tim(t, tmp_path / "o.tim", mjd_int=[50002, 50003], mjd_frac=[0.125, 1e-13],
              error_us=[0.5, 0.25])
    b = read_tim(tmp_path / "o.tim")
    assert b.mjd_int.tolist() == [50002, 50003] and b.mjd_frac.tolist() == [0.125, 1e-13]
    assert b.error_us.tolist() == [0.5, 0.25] and b.freq_mhz[0] == math.inf
    with pytest.raises(ValueError):
        write_tim(t, tmp_path / "x.tim", error_us=[1.0])


# --- bad input: one ParseError with file, line and reason ---------------------------------

def test_bad_malformed_number(tmp_path):
    e = _bad(tmp_path, "FORMAT 1\na 14x0 50000.1 1.0 pks\n")
    assert e.line == 2 and ":2:" in str(e) and "malformed number '14x0'" in str(e)
    e = _bad(tmp_path, "FORMAT 1\na 1400 5000a.1 1.0 pks\n")
    assert "malformed number" in str(e) and e.line == 2


def test_bad_unknown_site(tmp_path):
    e = _bad(tmp_path, "FORMAT 1\na 1400 50000.1 1.0 pks\nb 1400 50000.2 1.0 narnia\n")
    assert e.line == 3 and "'narnia'" in str(e)
    assert "observatory table" in str(e) and "aliases" in str(e)


def test_bad_empty_file(tmp_path):
    e = _bad(tmp_path, "FORMAT 1\nC nothing here\n")
    assert "no TOAs" in str(e) and e.line is None
    assert "no TOAs" in str(_bad(tmp_path, ""))


def test_bad_include(tmp_path):
    e = _bad(tmp_path, "FORMAT 1\na 1400 50000.1 1.0 pks\nINCLUDE missing.tim\n", "top.tim")
    assert e.line == 3 and str(tmp_path / "top.tim") in str(e) and "missing.tim" in str(e)
    e = _bad(tmp_path, "FORMAT 1\nINCLUDE self.tim\n", "self.tim")
    assert "recursion" in str(e)


def test_bad_too_few_columns_and_unknown_commands(tmp_path):
    e = _bad(tmp_path, "FORMAT 1\na 1400 50000.1 1.0\n")
    assert e.line == 2 and "4 columns" in str(e) and "name freq mjd error site" in str(e)
    e = _bad(tmp_path, "FORMAT 1\nEPHEM DE421\n")
    assert e.line == 2 and "unknown tim command 'EPHEM'" in str(e)
    e = _bad(tmp_path, "FORMAT 1\na 1400 50000.1 1.0 pks stray\n")
    assert "unexpected 'stray'" in str(e)
    e = _bad(tmp_path, "FORMAT 1\na 1400 50000.1 1.0 pks -fe\n")
    assert "flag -fe has no value" in str(e)
    # the first malformed pair of the line is named: a number where a flag name belongs, a lone
    # '-', a flag name starting with a digit or '.', a missing last value
    for flags, want in (("-fe L 3.5 -be x", "unexpected '3.5'"), ("-fe L - x", "unexpected '-'"),
                        ("-1 x -fe", "unexpected '-1'"), ("-.5 x", "unexpected '-.5'"),
                        ("-fe L -be", "flag -be has no value")):
        e = _bad(tmp_path, f"FORMAT 1\na 1400 50000.1 1.0 pks {flags}\n")
        assert e.line == 2 and want in str(e), (flags, str(e))
    e = _bad(tmp_path, "toa1 1400 50000.1 1.0 pks\n")
    assert "FORMAT 1" in str(e) and e.line == 1


def test_princeton_message(shared_data):
    with pytest.raises(ParseError) as exc:
        read_tim(PRINCETON)
    assert str(PRINCETON) in str(exc.value) and exc.value.line == 2
