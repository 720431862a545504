"""tempo2 par files: every shared file, unit rules, JUMPs, TCB, errors, round trips."""

import io
import math
import warnings
from fractions import Fraction

import pytest

from conftest import DATA, PINT_REF
from jaxtiming.errors import ParseError
from jaxtiming.io.par import (
    IFTE_K,
    TCBConversionWarning,
    UnusedParameterWarning,
    convert_tcb_to_tdb,
    parse_par,
    read_par,
    write_par,
)
from jaxtiming.io.tim import read_tim

from .reader_sample import PAR_SAMPLE, every_shared, sample_params

#: the fixed sample read file by file in the default run (tests/io/reader_sample.py says why these)
PARS = sample_params(PAR_SAMPLE)
IPTA_J0437 = DATA / "J0437-4715_IPTADR2" / "J0437-4715.IPTADR2.par"
REL = 1e-15  # float64 round trip: repr() is exact, re-derived epochs differ by <= 1 ulp
MINIMAL = "PSRJ J0000+0000\nRAJ 01:00:00\nDECJ 10:00:00\nF0 100.0\n"


def quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def _bad(text, tmp_path, name="bad.par"):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ParseError) as exc:
        quiet(read_par, p)
    assert str(p) in str(exc.value)
    return exc.value


def _check_parses(path):
    pf = quiet(read_par, path)
    assert pf.psr and pf.params["F0"] > 0 and pf.units == "TDB" and pf.path == str(path)
    assert pf.coords in ("equatorial", "ecliptic")


def _every(check, suffix):
    """``check`` on every shared file; one failure report naming each file that failed."""
    failed = []
    for path in every_shared(suffix):
        try:
            check(path)
        except Exception as e:  # noqa: BLE001 - collected, reported below
            failed.append(f"{path.relative_to(DATA)}: {type(e).__name__}: {e}")
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("path", PARS)
def test_sample_par_parses(path, shared_data):
    _check_parses(path)


@pytest.mark.slow
def test_every_shared_par_parses(shared_data):
    """test_sample_par_parses on every shared par file (their number grows with the data)."""
    _every(_check_parses, "par")


def test_j0437_like_values(shared_data):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every key is a model key: no warning at all
        pf = read_par(PINT_REF / "J0437_like.input.par")
    assert pf.params["RAJ"] == float(4 + Fraction(37, 60) + Fraction("15.8147635") / 3600)
    assert pf.params["DECJ"] == float(-(47 + Fraction(15, 60) + Fraction("08.624170") / 3600))
    assert pf.params["PBDOT"] == 3.73e-12 and pf.params["XDOT"] == 1.2e-14
    assert pf.params["KIN"] == 137.58 and pf.params["KOM"] == 207.8
    assert pf.params["ECC"] == 1.9179e-5 and pf.params["F0"] == 173.68794618476804
    assert pf.fit == {"RAJ", "DECJ", "PMRA", "PMDEC", "PX", "F0", "F1", "DM", "PB", "PBDOT",
                      "T0", "A1", "XDOT", "OM", "OMDOT", "ECC", "KOM", "KIN", "M2"}
    assert pf.epochs == {"POSEPOCH": (52005, 0.0), "PEPOCH": (52005, 0.0),
                         "DMEPOCH": (53211, 0.0), "T0": (52009, 0.852429)}
    assert (pf.psr, pf.binary, pf.ephem, pf.clock, pf.units) == ("J0437-4715", "DDK", "DE421",
                                                                  "TT(TAI)", "TDB")
    assert pf.raw("RAJ") == "RAJ 04:37:15.8147635 1"
    assert pf.uncertainties == {} and not pf.sini_kin and pf.jumps == ()


def test_tempo2_1e12_rule_and_aliases():
    pf = quiet(parse_par, MINIMAL + "PBDOT 3.73 1 0.2\nA1DOT 1.2\nE 0.1\nPB 1.0\nA1 1\n")
    assert pf.params["PBDOT"] == 3.73e-12 and pf.uncertainties["PBDOT"] == 0.2e-12
    assert pf.params["XDOT"] == 1.2e-12 and "A1DOT" not in pf.params  # A1DOT -> XDOT
    assert pf.params["ECC"] == 0.1
    pf = quiet(parse_par, MINIMAL + "XDOT 1.2\nPBDOT -3e-8\n")
    assert pf.params["XDOT"] == 1.2e-12 and pf.params["PBDOT"] == -3e-8  # |v| < 1e-7: as is


def test_fortran_exponents_and_ra_dec_details():
    pf = quiet(parse_par, "PSR 1748-2021E\nRAJ 17:48:52.75 1\nDECJ -00:21:29.0 1\n"
                          "F0 61.4854765541D0 1\nF1 -1.181D-15\nPEPOCH 53750\nDM 1.0d-3\n")
    assert pf.params["F1"] == -1.181e-15 and pf.params["DM"] == 1.0e-3
    assert pf.params["DECJ"] == float(-(Fraction(21, 60) + Fraction(29, 3600)))  # "-00:" sign
    assert pf.params["F0"] == 61.4854765541


def test_uncertainty_and_flag_columns():
    pf = quiet(parse_par, MINIMAL + "DM 2.64 0.00008\nPX 6.4 1 0.07\nPMRA 1 0\nPMDEC 2 0 0.5\n"
                          "KOM 207 2\n")
    assert pf.uncertainties["DM"] == 0.00008 and "DM" not in pf.fit  # third token: an error
    assert pf.uncertainties["PX"] == 0.07 and "PX" in pf.fit
    assert "PMRA" not in pf.fit and pf.uncertainties["PMDEC"] == 0.5
    assert "KOM" in pf.fit  # tempo2's flag 2 (global fit) counts as fitted
    pf = quiet(parse_par, "PSRJ X\nRAJ 01:00:00 1 0.36\nDECJ 10:00:00 1 3.6\nF0 1\n")
    assert pf.uncertainties["RAJ"] == pytest.approx(0.36 / 3600, rel=REL)  # s -> hours
    assert pf.uncertainties["DECJ"] == pytest.approx(3.6 / 3600, rel=REL)  # arcsec -> deg


def test_flag_columns_of_a_real_par(shared_data):
    pf = quiet(read_par, shared_data / "J0437-4715_PPTA_DR1E" / "J0437-4715.par")
    assert "DM" not in pf.fit and pf.flags["START"] == 1 and "START" not in pf.fit


def test_epochs_exact_pairs(shared_data):
    pf = quiet(read_par, IPTA_J0437, tcb="convert")
    i, f = pf.epochs["TZRMJD"]  # TZRMJD is a site time: not TCB-converted
    assert (i, f) == (53583, float("0.058159775232486"))
    assert abs(Fraction(i) + Fraction(f) - Fraction("53583.058159775232486")) < 1e-16


def test_sini_kin_and_ipta_jumps(shared_data):
    pf = quiet(read_par, IPTA_J0437)
    assert pf.sini_kin and "SINI" not in pf.params and pf.binary == "T2"
    assert len(pf.jumps) == 57                             # 57 JUMP lines in the file ...
    assert sum(j.fit for j in pf.jumps) == 31              # ... 31 of them fitted
    assert [j.name for j in pf.jumps[:3]] == ["JUMP1", "JUMP2", "JUMP3"]
    j1 = pf.jumps[0]
    assert (j1.kind, j1.selector, j1.offset_s, j1.fit) == ("flag", ("-g", "10CM_PDFB1"),
                                                           -6.638868177949e-06, True)
    assert pf.params["JUMP1"] == -6.638868177949e-06 and "JUMP1" in pf.fit
    j7 = pf.jumps[6]
    assert j7.selector == ("-g", "20CM_PDFB4") and not j7.fit and "JUMP7" not in pf.fit
    assert pf.jumps[32].selector == ("-caspsr", "1") and not pf.jumps[32].fit
    assert pf.raw("JUMP7") == "JUMP -g 20CM_PDFB4 0 0"
    assert pf.clock == "TT(BIPM2015)" and pf.ephem == "DE436"  # CLK key


def test_jump_forms_and_selects(tmp_path):
    pf = quiet(parse_par, MINIMAL + "JUMP -fe L-wide 1e-6 1 2e-8\nJUMP MJD 50000 50001 2e-6 0\n"
                          "JUMP FREQ 1000 2000 3e-6 1\nJUMP TEL ao 4e-6\nJUMP NAME abc 5e-6 1\n"
                          "JUMP -B 20CM\n")
    kinds = [j.kind for j in pf.jumps]
    assert kinds == ["flag", "mjd", "freq", "tel", "name", "flag"]
    assert pf.uncertainties["JUMP1"] == 2e-8 and pf.fit >= {"JUMP1", "JUMP3", "JUMP5", "JUMP6"}
    assert "JUMP2" not in pf.fit and "JUMP4" not in pf.fit and pf.params["JUMP6"] == 0.0
    tim = tmp_path / "t.tim"
    tim.write_text("FORMAT 1\nabc1 1400 50000.5 1 ao -fe L-wide\nx 500 50001.0 1 gbt -fe S\n"
                   "y 3000 50002 1 3 -fe L-wide\n")
    t = read_tim(tim)
    masks = [j.selects(t).tolist() for j in pf.jumps]
    assert masks == [[True, False, True], [True, False, False], [True, False, False],
                     [True, False, True], [True, False, False], [False, False, False]]


def test_clk_and_clock_keys():
    assert quiet(parse_par, MINIMAL + "CLK TT(BIPM2015)\n").clock == "TT(BIPM2015)"
    assert quiet(parse_par, MINIMAL + "CLOCK TT(TAI)\n").clock == "TT(TAI)"
    assert quiet(parse_par, MINIMAL).clock is None
    with pytest.raises(ParseError, match="given twice"):
        quiet(parse_par, MINIMAL + "CLK TT(TAI)\nCLOCK TT(TAI)\n")


def test_tcb_is_converted_with_a_warning_or_refused(shared_data):
    path = DATA / "examples_small" / "tempo2_example1_J1028-5819" / "example1.par"
    with pytest.warns(TCBConversionWarning, match=str(path)), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore", UnusedParameterWarning)
        pf = read_par(path)
    assert pf.units == "TDB" and pf.tcb_converted
    assert pf.params["F0"] == 10.94053230 * IFTE_K and pf.params["F1"] == -1.93e-12 * IFTE_K**2
    assert pf.params["DM"] == 96.525 * IFTE_K
    shift = (54562 - 43144.0003725) * (IFTE_K - 1) / IFTE_K
    assert abs(pf.params["PEPOCH"] - (54562 - shift)) < 1e-11
    assert pf.epochs["PEPOCH"][0] == 54561
    with pytest.raises(ParseError) as exc:
        quiet(read_par, path, tcb="refuse")
    assert str(path) in str(exc.value) and "TCB" in str(exc.value) and exc.value.line == 11
    pf = quiet(parse_par, MINIMAL + "UNITS TDB\n")
    assert convert_tcb_to_tdb(pf) is pf


def test_ecliptic_par_is_kept(shared_data):
    pf = quiet(read_par, DATA / "J1713+0747_NANOGrav_11yv0_short" / "J1713+0747_ddk_simple.par")
    assert pf.coords == "ecliptic" and "ELONG" in pf.params and "RAJ" not in pf.params
    pf = quiet(read_par, DATA / "J1713+0747_NANOGrav_11yv0_short" / "J1713+0747_small.gls.par")
    assert pf.coords == "ecliptic" and "PMELONG" in pf.params  # LAMBDA/BETA/PMLAMBDA aliases


def test_unknown_keys_kept_warned_once_and_written_back(tmp_path):
    p = tmp_path / "u.par"
    p.write_text(MINIMAL + "FOO 1 2 3\nTNEF -group X 0.9\nDMX_0001 1e-3 1\nTNEF -group Y 1.1\nBAR x\n")
    with pytest.warns(UnusedParameterWarning) as rec:
        pf = read_par(p)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert str(p) in msg and "FOO" in msg and "BAR" in msg and "TNEF" not in msg and "DMX_0001" not in msg
    n = MINIMAL.count("\n")                     # the grouped warning names each key's line
    assert f"FOO (line {n + 1})" in msg and f"BAR (line {n + 5})" in msg, msg
    assert [u.key for u in pf.unused] == ["FOO", "BAR"]
    # noise lines and DMX values are interpreted now (noise terms, a fitted DMX parameter)
    assert [(n.kind, n.flag, n.value, n.x) for n in pf.noise] == [("TNEF", "group", "X", 0.9),
                                                                ("TNEF", "group", "Y", 1.1)]
    assert pf.params["DMX_0001"] == 1e-3 and "DMX_0001" in pf.fit and "FOO" not in pf.params
    out = io.StringIO()
    write_par(pf, out)
    text = out.getvalue()
    assert "FOO 1 2 3\n" in text and "TNEF -group Y 1.1\n" in text and "DMX_0001" in text
    assert read_par(io_path(tmp_path, text)).params["DMX_0001"] == 1e-3


def test_noise_model_keys_are_not_unused_and_ignored_settings_are_named(tmp_path):
    """RNAMP/RNIDX (tempo red noise) and the other keys the noise model reads are not reported as
    unused; recognised settings that are not applied (T2CMETHOD TEMPO, ...) are named, with their
    values and lines, in the same one warning per file."""
    from jaxtiming.io.par import IGNORED_SETTINGS, NOISE_MODEL_KEYS
    from jaxtiming.noise import noise_from_par
    from jaxtiming.noise.readers import _GP_KEYS

    assert NOISE_MODEL_KEYS == set(_GP_KEYS) | {"T2ECORR"}      # the keys noise_from_par reads
    n = MINIMAL.count("\n")
    p = tmp_path / "n.par"
    p.write_text(MINIMAL + "RNAMP 0.05\nRNIDX -3.4\nT2ECORR -f X 0.5\nT2CMETHOD TEMPO\nPLANET_SHAPIRO N\nINFO -f\n"
                 "EPHVER 2\n")
    with pytest.warns(UnusedParameterWarning) as rec:
        pf = read_par(p)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "RNAMP" not in msg and "RNIDX" not in msg and "T2ECORR" not in msg and "EPHVER" not in msg
    assert f"1 keyword(s) kept but not used by the jaxtiming model (written back unchanged): INFO (line {n + 6})" in msg
    assert (f"2 setting(s) recognised but not applied (jaxtiming's own method applies): T2CMETHOD TEMPO "
            f"(line {n + 4}), PLANET_SHAPIRO N (line {n + 5})") in msg
    assert {"T2CMETHOD", "PLANET_SHAPIRO"} <= IGNORED_SETTINGS and "EPHVER" not in IGNORED_SETTINGS
    spec = noise_from_par(pf)                                  # read, as the warning no longer says otherwise
    assert spec.red is not None and [w.kind for w in spec.white] == ["ECORR"]
    q = tmp_path / "q.par"
    q.write_text(MINIMAL + "RNAMP 0.05\nRNIDX -3.4\nCLK TT(TAI)\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")                          # nothing unused, nothing ignored: silent
        read_par(q)
    q.write_text(MINIMAL + "TIMEEPH FB90\n")
    with pytest.warns(UnusedParameterWarning, match=rf"q.par: 1 setting\(s\) recognised but not applied .*: "
                                                    rf"TIMEEPH FB90 \(line {n + 1}\)$"):
        read_par(q)


def io_path(tmp_path, text):
    q = tmp_path / "back.par"
    q.write_text(text)
    return q


# --- bad input: one ParseError with file, line and reason ---------------------------------

def test_bad_malformed_number(tmp_path):
    e = _bad(MINIMAL.replace("F0 100.0", "F0 17x.3"), tmp_path)
    assert e.line == 4 and ":4:" in str(e) and "malformed number '17x.3'" in str(e)


def test_bad_missing_required_keys(tmp_path):
    e = _bad(MINIMAL.replace("F0 100.0\n", ""), tmp_path)
    assert "missing required parameter F0" in str(e)
    e = _bad(MINIMAL.replace("PSRJ J0000+0000\n", ""), tmp_path)
    assert "pulsar name" in str(e)
    e = _bad(MINIMAL.replace("DECJ 10:00:00\n", ""), tmp_path)
    assert "RAJ/DECJ" in str(e)
    e = _bad(MINIMAL + "F1 -1e-15\n", tmp_path)
    assert "PEPOCH" in str(e)


def test_bad_empty_file(tmp_path):
    e = _bad("# only a comment\n\n", tmp_path)
    assert "empty par file" in str(e)
    e = _bad("", tmp_path)
    assert "empty" in e.reason


@pytest.mark.parametrize("line, reason", [
    ("F0 -1.0", "F0 must be > 0"), ("ECC 1.2", "ECC must be in [0, 1)"),
    ("SINI 1.5", "SINI must be in [0, 1]"), ("KIN 190", "KIN must be in [0°, 180°]"),
    ("RAJ 25:00:00", "outside 0h-24h"), ("DECJ 10:61:00", "out of range"),
    ("PX 1.0 3 0.1", "fit flag must be 0 or 1"), ("DM 1.0 -0.1", "negative uncertainty"),
    ("F2 1 1 1 1", "too many columns"), ("JUMP 0.1 1", "JUMP must be"), ("F0 200", "given twice"),
])
def test_bad_values(tmp_path, line, reason):
    text = MINIMAL.replace("F0 100.0\n", "") if line.startswith("F0 -") else MINIMAL
    if line.startswith(("RAJ", "DECJ")):
        text = text.replace(line.split()[0] + " ", "OLD ")
    e = _bad(text + line + "\n", tmp_path)
    assert reason in str(e) and f":{text.count(chr(10)) + 1}:" in str(e)


def test_px_may_be_negative():
    assert quiet(parse_par, MINIMAL + "PX -0.3 1\n").params["PX"] == -0.3


# --- round trips ---------------------------------------------------------------------------

def _same(a, b):
    assert a.params.keys() == b.params.keys()
    for k in a.params:
        assert a.params[k] == pytest.approx(b.params[k], rel=REL, abs=0), k
    assert a.epochs.keys() == b.epochs.keys()
    for k, (i, f) in a.epochs.items():
        assert abs((b.epochs[k][0] - i) + (b.epochs[k][1] - f)) < 1e-15, k
    assert a.fit == b.fit and a.sini_kin == b.sini_kin and a.binary == b.binary
    assert a.uncertainties.keys() == b.uncertainties.keys()
    for k in a.uncertainties:
        assert a.uncertainties[k] == pytest.approx(b.uncertainties[k], rel=REL), k
    assert [(j.kind, j.selector, j.fit) for j in a.jumps] == [(j.kind, j.selector, j.fit)
                                                               for j in b.jumps]
    assert [(u.key, u.raw_tokens) for u in a.unused] == [(u.key, u.raw_tokens) for u in b.unused]


def _check_round_trip(path, out):
    pf = quiet(read_par, path)
    write_par(pf, out)
    _same(pf, quiet(read_par, out))


@pytest.mark.parametrize("path", PARS)
def test_round_trip(path, tmp_path, shared_data):
    _check_round_trip(path, tmp_path / "out.par")


@pytest.mark.slow
def test_every_shared_par_round_trips(tmp_path, shared_data):
    """test_round_trip on every shared par file."""
    _every(lambda path: _check_round_trip(path, tmp_path / "out.par"), "par")


def test_round_trip_with_new_values(shared_data, tmp_path):
    pf = quiet(read_par, IPTA_J0437)  # TCB-converted, so most values are new floats already
    new = {"F0": pf.params["F0"] * (1 + 3e-13), "RAJ": pf.params["RAJ"] + 1.234567e-9,
           "DECJ": pf.params["DECJ"] - 7.654321e-9, "PEPOCH": 55000.123456789012,
           "PBDOT": 3.1e-12, "JUMP1": 1.5e-6, "F2": 1e-27}
    write_par(pf, tmp_path / "new.par", params=new, uncertainties={"F0": 1e-13, "RAJ": 1e-9})
    back = quiet(read_par, tmp_path / "new.par")
    for k, v in new.items():
        assert back.params[k] == pytest.approx(v, rel=REL, abs=0), k
    for k in ("RAJ", "DECJ"):  # < 1e-12 arcsec: the written string reads back exactly
        assert abs(back.params[k] - new[k]) * (54000 if k == "RAJ" else 3600) < 1e-12
    assert back.uncertainties["F0"] == pytest.approx(1e-13, rel=REL)
    assert back.uncertainties["RAJ"] == pytest.approx(1e-9, rel=REL)
    with pytest.raises(ValueError, match="FOO"):
        write_par(pf, io.StringIO(), params={"FOO": 1.0})


def test_write_keeps_digits_of_unchanged_values(shared_data):
    pf = quiet(read_par, DATA / "J1713+0747_Zhu2015_21yr" / "1713.Feb.T2.par")
    out = io.StringIO()
    write_par(pf, out)
    f0 = pf.raw("F0").split()[1]
    assert f" {f0} " in out.getvalue() and len(f0) > 18
    assert math.isfinite(pf.params["F0"])


def test_format_exact_reads_back_as_float64_and_remainder():
    """The shortest decimal whose float64 and sub-ulp remainder (as the reader keeps F0) are the
    value's: a float64 is its repr; a float64 + remainder takes ~33 digits and reads back bit for
    bit; exact values written by write_par read back so (F0, an E-12 key, an epoch)."""
    import numpy as np

    from jaxtiming.io.par import format_exact
    from jaxtiming.pulsar import f0_remainder

    rng = np.random.default_rng(0)
    for _ in range(300):
        h = float(10 ** rng.uniform(-20, 4) * rng.choice([-1, 1]))
        lo = float(rng.uniform(-0.5, 0.5) * math.ulp(h))
        x = Fraction(h) + Fraction(lo)
        text = format_exact(x)
        back = Fraction(text)
        assert float(back) == float(x) and float(back - Fraction(float(back))) == float(x - Fraction(float(x))), text
        assert len(text.lstrip("-").replace(".", "").split("E")[0].lstrip("0")) <= 40, text
        assert format_exact(h) == repr(h) == format_exact(Fraction(h))
    f0 = Fraction(173.6879458121843) + Fraction(3, 10) * Fraction(math.ulp(173.6879458121843))
    pf = quiet(parse_par, MINIMAL + "PEPOCH 55000\nPBDOT 1.5 1\nT0 55000.1 1\n")
    out = io.StringIO()
    t0 = Fraction(55000) + Fraction(1, 10) + Fraction(1, 10**17)
    write_par(pf, out, params={"F0": f0, "PBDOT": Fraction(3, 2 * 10**12), "T0": t0})
    back = quiet(parse_par, out.getvalue())
    assert back.params["F0"] == float(f0) and f0_remainder(back) == float(f0 - Fraction(float(f0)))
    assert back.raw("PBDOT").split()[1] == "1.5"                # unchanged: the file's digits (1e-12 units)
    i, f = back.epochs["T0"]
    assert (i, f) == (55000, float(Fraction(1, 10) + Fraction(1, 10**17)))
