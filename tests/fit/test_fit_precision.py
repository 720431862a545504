"""A fitted value keeps its full precision on the way out: ``fit --json``'s ``value_text`` and the par
file :func:`~jaxtiming.io.par.write_par` writes from :meth:`FitResult.par_values` read back as the
value the fit holds — F0 as float64 + its sub-ulp remainder (``f0_lo``), an epoch as its exact
(int, frac) — to far better than 1e-3 σ (issue 25: a fitted F0 written as a float64 moves by up to
½ ulp).  A small synthetic binary (80 TOAs), F0 and TASC given with more digits than a float64
holds.  Measured: σ(F0) = 5.4e-13 Hz, the float64 F0 alone 0.04 σ (WLS) / 0.05 σ (GLS) from the fitted
value; TASC's remainder (9e-13 d) is 1e-4 σ, checked bit for bit with the model's residuals."""

import json
import math
import warnings
from fractions import Fraction

import numpy as np
import pytest

from jaxtiming.cli import main
from jaxtiming.fit import fit
from jaxtiming.io.par import format_exact, read_par, write_par
from jaxtiming.pulsar import f0_remainder, load_pulsar

#: how far a value read back may be from the fitted one, in units of its formal error
TOL_SIGMA = 1e-3

_F0 = Fraction(290.2546088032840) + Fraction(4, 10) * Fraction(math.ulp(290.2546088032840))   # 0.4 ulp below
_TASC = "55000.123456789012345678"
PAR = f"""PSRJ J0000+0000
RAJ 05:00:00.0
DECJ 10:00:00.0
F0 {format_exact(_F0)} 1
F1 -1e-15 1
PEPOCH 55000
DM 10.0
BINARY ELL1
PB 1.5 1
A1 2.0 1
TASC {_TASC} 1
EPS1 1e-5 1
EPS2 2e-5 1
EPHEM DE421
CLK TT(TAI)
UNITS TDB
"""


def _load(par, tim):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(par, tim)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("precision")
    (d / "p.par").write_text(PAR)
    rng = np.random.default_rng(5)
    day = np.sort(rng.uniform(-600, 600, 80)).astype(int)
    frac = rng.uniform(0, 1, 80)
    noise = 0.5e-6 * rng.standard_normal(80)
    for _ in range(3):                                 # TOAs on the model, plus 0.5 µs of noise
        (d / "p.tim").write_text("FORMAT 1\n" + "".join(f"t{i} 1400.0 {55000 + a}{f'{b:.15f}'[1:]} 0.5 @\n"
                                                         for i, (a, b) in enumerate(zip(day, frac))))
        frac = frac - (np.asarray(_load(d / "p.par", d / "p.tim").residuals()) - noise) / 86400.0
    return d / "p.par", d / "p.tim"


def _pair(x):
    """(float64, remainder) of an exact value: what the reader and the model hold of it."""
    return float(x), float(x - Fraction(float(x)))


def _read_back(res, path):
    """{name: exact value} of a written par file, as the reader and the model hold it."""
    par = read_par(path)
    out = {k: Fraction(par.params[k]) for k in res.names if k != "Offset"}
    out["F0"] += Fraction(f0_remainder(par))
    i, f = par.epochs["TASC"]
    out["TASC"] = Fraction(i) + Fraction(f)
    return out


@pytest.mark.parametrize("how", [dict(fitter="wls", iterations=2), dict(fitter="gls", noise="white", iterations=3)])
def test_written_values_read_back_as_the_fit(files, tmp_path, how):
    psr = _load(*files)
    assert psr.data["f0_lo"] != 0                      # the par file's F0 is not a float64
    res = fit(psr, **how)
    err = dict(zip(res.names, res.formal_error))
    assert set(res.remainders) == {"F0", "TASC"}
    # the test has teeth: the float64 alone is off by more than the tolerance
    assert abs(Fraction(res.values["F0"]) - res.exact_value("F0")) / err["F0"] > 10 * TOL_SIGMA
    out = tmp_path / "fitted.par"
    write_par(psr.par, out, params=res.par_values(), uncertainties={k: err[k] for k in res.names if k != "Offset"})
    back = _read_back(res, out)
    for k in back:
        assert abs(back[k] - res.exact_value(k)) / err[k] < TOL_SIGMA, k
    assert _pair(back["F0"]) == _pair(res.exact_value("F0"))          # float64 and remainder, bit for bit
    # the model at the values read back is the fitted model (WLS: its re-evaluated residuals, less
    # the fitted Offset, which no par file holds)
    if how["fitter"] == "wls":
        dr = np.asarray(_load(out, files[1]).residuals()) - res.refit_residuals_s
        assert np.max(np.abs(dr - dr.mean())) < 1e-12
    # the JSON: the float for convenience, and every digit as text
    d = res.to_dict()["parameters"]
    assert d["F0"]["value"] == res.values["F0"]
    for k in back:
        assert abs(Fraction(d[k]["value_text"]) - res.exact_value(k)) / err[k] < TOL_SIGMA, k
    assert d["F1"]["value_text"] == repr(float(res.values["F1"]))           # no remainder: the float's repr


def test_fit_json_carries_every_digit(files, capsys):
    par, tim = files
    assert main(["fit", "--par", str(par), "--tim", str(tim), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["parameters"]
    res = fit(_load(par, tim))
    assert got["F0"]["value_text"] == res.value_text("F0")
    assert _pair(Fraction(got["F0"]["value_text"])) == _pair(res.exact_value("F0"))
    assert got["F0"]["value"] == res.values["F0"]
    assert main(["fit", "--par", str(par), "--tim", str(tim)]) == 0
    assert res.value_text("F0") in capsys.readouterr().out      # the table too
