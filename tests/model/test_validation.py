"""Semantic validation at the model boundary (:mod:`jaxtiming.model.validate`), one case per
check, each through :func:`jaxtiming.pulsar.load_pulsar` (the one place that calls it) with
its one-line message asserted.

Values the par reader already refuses (F0 ≤ 0, PB ≤ 0, ECC, SINI: ParseError) reach the model
check only from a :class:`ParFile` edited in code (``dataclasses.replace``), which is what
these tests do; M2 < 0 and duplicate TOAs pass the readers and are caught here from the files.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from jaxtiming.errors import FitError, ModelError, ParseError
from jaxtiming.fit import wls_fit
from jaxtiming.io.par import NoiseTerm, parse_par
from jaxtiming.io.tim import read_tim
from jaxtiming.model.validate import DuplicateToaWarning, ZeroDofWarning, check_toas
from jaxtiming.pulsar import load_pulsar

B = ("PSRJ J0000+0000\nRAJ 10:00:00.0 1\nDECJ 10:00:00.0 1\nF0 100.0 1\nPEPOCH 55000\n"
     "DM 10.0\n")
TOAS = "".join(f"t{i} 1400.0 {55000 + 10 * i}.0 1.5 pks -f x\n" for i in range(8))


@pytest.fixture()
def tim(tmp_path):
    p = tmp_path / "t.tim"
    p.write_text("FORMAT 1\n" + TOAS)
    return read_tim(p)


def _load(par, tim, **kw):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="no clock directory")
        return load_pulsar(par, tim, **kw)


def _edited(text=B, **params):
    pf = parse_par(text, path="b.par")
    return dataclasses.replace(pf, params={**pf.params, **params})


def test_valid_inputs_pass(tim):
    psr = _load(_edited(TZRFRQ=math.inf), tim)  # TZRFRQ inf: tempo2's infinite frequency
    assert psr.fit_names == ("Offset", "RAJ", "DECJ", "F0")


BINARY = B + "BINARY DD\nPB 1.5\nA1 2.0\nT0 55000\nOM 10\nECC 0.1\nM2 0.2\nSINI 0.9\n"


@pytest.mark.parametrize("text, params, msg", [
    (B, {"DM": math.nan}, "b.par:6: DM = nan: every parameter value must be finite"),
    (B, {"DM": math.inf}, "b.par:6: DM = inf: every parameter value must be finite"),
    (B, {"F0": -1.0}, "b.par:4: F0 = -1.0 must be > 0 (spin frequency, Hz)"),
    (B, {"F0": 0.0}, "b.par:4: F0 = 0.0 must be > 0 (spin frequency, Hz)"),
    (BINARY, {"PB": 0.0}, "b.par:8: PB = 0.0 must be > 0 (orbital period, d)"),
    (BINARY, {"ECC": 1.0}, "b.par:12: ECC = 1.0 must be in [0, 1) (eccentricity of a bound orbit)"),
    (BINARY, {"ECC": -0.1}, "b.par:12: ECC = -0.1 must be in [0, 1)"),
    (BINARY, {"SINI": 1.5}, "b.par:14: SINI = 1.5 must satisfy |SINI| <= 1"),
    (BINARY, {"SINI": -1.01}, "b.par:14: SINI = -1.01 must satisfy |SINI| <= 1"),
    (BINARY, {"M2": -0.2}, "b.par:13: M2 = -0.2 must be >= 0 (companion mass, Msun)"),
    (B, {"EPS1": 0.8, "EPS2": 0.6}, "b.par: EPS1: sqrt(EPS1^2 + EPS2^2) = 1.0 must be < 1"),
])
def test_parameter_checks(tim, text, params, msg):
    with pytest.raises(ModelError) as ei:
        _load(_edited(text, **params), tim)
    assert msg in str(ei.value) and "\n" not in str(ei.value)


def test_negative_m2_from_the_file(tim):
    # the par reader accepts M2 < 0 (no range rule there); the model boundary does not
    text = BINARY.replace("M2 0.2", "M2 -0.2")
    with pytest.raises(ModelError, match=r"^b\.par:13: M2 = -0\.2 must be >= 0"):
        _load(parse_par(text, path="b.par"), tim)


@pytest.mark.parametrize("kind, x, msg", [
    ("T2EFAC", 0.0, "b.par:7: T2EFAC -f x = 0.0 must be > 0"),
    ("T2EFAC", -2.0, "b.par:7: T2EFAC -f x = -2.0 must be > 0"),
    ("TNEF", 0.0, "b.par:7: TNEF -f x = 0.0 must be > 0"),
    ("T2EQUAD", -1.0, "b.par:7: T2EQUAD -f x = -1.0 must be >= 0"),
])
def test_noise_term_checks(tim, kind, x, msg):
    pf = dataclasses.replace(parse_par(B, path="b.par"), noise=(NoiseTerm(kind, "f", "x", x, 7),))
    with pytest.raises(ModelError) as ei:
        _load(pf, tim)
    assert msg in str(ei.value)


def test_efac_in_files_is_refused_by_the_readers(tmp_path):
    with pytest.raises(ParseError, match=r"b\.par:7: T2EFAC -2 must be > 0"):
        parse_par(B + "T2EFAC -f x -2\n", path="b.par")
    p = tmp_path / "e.tim"
    p.write_text("FORMAT 1\nEFAC 0\n" + TOAS)
    with pytest.raises(ParseError, match=r"e\.tim:2: EFAC 0 must be > 0"):
        read_tim(p)


@pytest.mark.parametrize("value", [0.0, -1.5, math.nan, math.inf])
def test_toa_sigma_checks(tim, value):
    err = np.array(tim.error_us, dtype=float)
    err[3] = value
    bad = dataclasses.replace(tim, error_us=err)
    with pytest.raises(ModelError) as ei:
        _load(parse_par(B, path="b.par"), bad)
    assert f"t.tim:5: TOA uncertainty {value!r} us (after the noise terms) must be finite and > 0 " \
           "(1 TOA(s))" in str(ei.value)


def test_sigma_zero_from_tim_commands(tmp_path):
    # ESET 0 sets σ = 0 for the TOAs that follow: the reader refuses it, naming the first TOA
    p = tmp_path / "s.tim"
    p.write_text("FORMAT 1\nESET 0\n" + TOAS)
    with pytest.raises(ParseError, match=r"s\.tim:3: TOA uncertainty 0\.0 us after EFAC"):
        read_tim(p)


def test_duplicate_toas_warn_naming_them(tmp_path):
    p = tmp_path / "d.tim"
    p.write_text("FORMAT 1\n" + TOAS + "t3again 1400.0 55030.0 1.5 pks -f y\n")
    with pytest.warns(DuplicateToaWarning, match=r"d\.tim: 1 duplicate TOA\(s\) \(same site, "
                      r"frequency and MJD as an earlier one; each is counted in the fit\), first "
                      r"\S*d\.tim:10 \(as \S*d\.tim:5\)$"):
        psr = _load(parse_par(B, path="b.par"), read_tim(p))
    assert len(psr.tim) == 9  # accepted, as tempo2 and PINT accept it


def test_more_fitted_parameters_than_toas(tmp_path):
    # the case: 3 TOAs, 5 fitted parameters → was exit 0, dof −2, NaN errors
    p = tmp_path / "three.tim"
    p.write_text("FORMAT 1\n" + "".join(TOAS.splitlines(keepends=True)[:3]))
    par = parse_par(B.replace("DM 10.0", "DM 10.0 1"), path="b.par")
    with pytest.raises(FitError) as ei:
        _load(par, read_tim(p))
    assert str(ei.value).endswith("three.tim: 5 fitted parameters (Offset, RAJ, DECJ, F0, DM) "
                                  "but only 3 TOAs: degrees of freedom -2 < 0")


def test_as_many_fitted_parameters_as_toas_warns(tmp_path):
    p = tmp_path / "four.tim"
    p.write_text("FORMAT 1\n" + "".join(TOAS.splitlines(keepends=True)[:4]))
    with pytest.warns(ZeroDofWarning, match="4 fitted parameters and 4 TOAs: zero degrees of "
                      "freedom"):
        _load(parse_par(B, path="b.par"), read_tim(p))


def test_explicit_fit_list_is_counted(tim):
    with pytest.raises(FitError, match="9 fitted parameters .* but only 8 TOAs"):
        _load(parse_par(B, path="b.par"), tim,
              fit=["RAJ", "DECJ", "F0", "F1", "F2", "DM", "DM1", "DM2"])


def test_no_toas_left(tim):
    empty = dataclasses.replace(tim, names=tim.names[:0], error_us=tim.error_us[:0])
    with pytest.raises(ModelError, match=r"t\.tim: no TOAs left to model"):
        check_toas(empty)


def test_duplicate_toas_in_published_data(shared_data):
    """NANOGrav 9-yr J1738+0333 repeats 57 TOA lines (e.g. lines 2115 and 2335 are identical;
    counted independently with ``awk '{print $2, $3, $5}' | sort | uniq -d``): accepted, warned."""
    tim = read_tim(shared_data / "NANOGrav_9yv1" / "J1738+0333_NANOGrav_9yv1.tim")
    with pytest.warns(DuplicateToaWarning, match=r"57 duplicate TOA\(s\) .* first \S+\.tim:2335 \(as \S+\.tim:2115\),"):
        check_toas(tim)


def test_cli_fit_with_negative_dof_fails(tmp_path, capsys):
    # the issue: 3 TOAs and 5 fitted parameters exited 0 with dof -2 and NaN errors
    from jaxtiming.cli import main

    (tmp_path / "b.par").write_text(B.replace("DM 10.0", "DM 10.0 1"))
    (tmp_path / "t.tim").write_text("FORMAT 1\n" + "".join(TOAS.splitlines(keepends=True)[:3]))
    assert main(["fit", "--par", str(tmp_path / "b.par"), "--tim", str(tmp_path / "t.tim")]) == 2
    assert "5 fitted parameters (Offset, RAJ, DECJ, F0, DM) but only 3 TOAs" in capsys.readouterr().err


def test_fit_with_too_many_parameters(tim):
    psr = _load(parse_par(B, path="b.par"), tim)
    with pytest.raises(FitError, match="9 fitted parameters .* but only 8 TOAs"):
        wls_fit(psr, fit=("Offset", "RAJ", "DECJ", "F0", "F1", "F2", "DM", "DM1", "DM2"))


def test_fit_list_takes_par_file_aliases():
    """A fit list may name a parameter by its par-file alias (A1DOT is XDOT, E is ECC)."""
    import warnings

    import jaxtiming as jt
    from jaxtiming.pulsar import load_pulsar

    p = jt.builtin_pulsar("J1713+0747")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q = load_pulsar(p.par, p.tim, fit=["F0", "A1DOT", "E"])
    assert q.fit_names == ("Offset", "F0", "XDOT", "ECC")
