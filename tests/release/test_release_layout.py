"""The release loader on a release's own layout (``DIR/par/`` + ``DIR/tim/``, NANOGrav naming) with a
tempo2 alternate par file: ``residuals --array`` takes the tempo-format file and says so in one
line, ``--par-suffix`` takes the other; ``load_array(par_suffix=)`` alike."""

import json
import warnings

import pytest

from jaxtiming.cli import main
from jaxtiming.io.array_spec import ParChoiceWarning


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """Two synthetic pulsars as PSR_X.gls.par / PSR_X.tim under par/ and tim/; the first has a
    tempo2 alternate PSR_X.gls.t2.par whose pulsar name differs (so the one taken shows)."""
    from jaxtiming.io.par import write_par
    from jaxtiming.io.tim import write_tim
    from jaxtiming.simulate.synthetic import synthetic_array

    d = tmp_path_factory.mktemp("release")
    (d / "par").mkdir()
    (d / "tim").mkdir()
    ps = synthetic_array(2, span_yr=(3.0,), cadence_days=60.0)
    for p in ps:
        write_par(p.par, d / "par" / f"{p.name}_NG.gls.par")
        write_tim(p.tim, d / "tim" / f"{p.name}_NG.tim")
    text = (d / "par" / f"{ps[0].name}_NG.gls.par").read_text()
    (d / "par" / f"{ps[0].name}_NG.gls.t2.par").write_text(text.replace(ps[0].name, "ALTERNATE"))
    return d, sorted(p.name for p in ps), ps[0].name


def test_residuals_array_reads_par_tim_folders_and_reports_the_choice(release, capsys):
    d, names, alt = release                  # rows in the order of the file stems
    assert main(["residuals", "--array", str(d), "--json"]) == 0
    cap = capsys.readouterr()
    assert [r["pulsar"] for r in json.loads(cap.out)["pulsars"]] == names
    line = [ln for ln in cap.err.splitlines() if "several par files" in ln]
    assert len(line) == 1 and f"{alt}_NG.gls.par (not {alt}_NG.gls.t2.par)" in line[0]
    assert main(["residuals", "--array", str(d), "--json", "--par-suffix", ".gls.t2.par"]) == 0
    cap = capsys.readouterr()
    assert [r["pulsar"] for r in json.loads(cap.out)["pulsars"]] == ["ALTERNATE" if n == alt else n for n in names]
    assert f"{alt}_NG.gls.t2.par (not {alt}_NG.gls.par)" in cap.err
    assert main(["residuals", "--array", str(d), "--par-suffix", ".gls.t3.par"]) == 2
    assert "no par file par/*.gls.t3.par" in capsys.readouterr().err
    assert main(["residuals", "--pulsar", "J0437-4715", "--par-suffix", ".gls.par"]) == 2
    assert "--par-suffix applies to --array only" in capsys.readouterr().err


def test_load_array_par_suffix(release):
    from jaxtiming.release import load_array

    d, _, alt = release
    with pytest.warns(ParChoiceWarning, match="par_suffix .gls.t2.par"), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)         # no clock directory, no noise file
        warnings.simplefilter("always", ParChoiceWarning)
        members = load_array(d, par_suffix=".gls.t2.par", pulsars=["ALTERNATE"])
    assert [m.name for m in members] == ["ALTERNATE"] and members[0].par_path.name.endswith(".gls.t2.par")
    assert members[0].tim_path == d / "tim" / f"{alt}_NG.tim"


@pytest.mark.parametrize("argv, msg", [
    (["inject", "--pulsar", "J0437-4715", "--amplitude", "1e-14", "-o", "{tmp}/x.npz"],
     "--par-suffix applies to --array only"),
    (["sweep", "--pulsar", "J0437-4715", "-o", "{tmp}/x.nc"], "--par-suffix applies to --array DIR only"),
    (["impact", "--feather", "{tmp}", "-o", "{tmp}/o"],
     "par_suffix (--par-suffix) chooses among the par files of array"),
])
def test_par_suffix_without_a_release_directory_is_an_error(argv, msg, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in argv] + ["--par-suffix", ".gls.t2.par"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0], err


def test_a_fit_that_stops_leaves_its_row_and_the_release_goes_on(release, capsys, monkeypatch):
    """One pulsar's FitError (here raised for the first pulsar) is that row's ``fit_error`` and a
    ``fit failed`` warning, its post-fit values NaN; the other pulsar is fitted as usual."""
    import math

    import jaxtiming.release.load as L
    from jaxtiming.errors import FitError

    d, names, _ = release
    real = L.wls_fit

    def fail_first(psr, **kw):
        if psr.name == names[0]:
            raise FitError(f"{psr.name}: fit iteration 1 left the timing model's domain: SINI = 1.0004")
        return real(psr, **kw)

    monkeypatch.setattr(L, "wls_fit", fail_first)
    assert main(["residuals", "--array", str(d), "--json"]) == 0
    rows = {r["pulsar"]: r for r in json.loads(capsys.readouterr().out)["pulsars"]}
    bad, good = rows[names[0]], rows[names[1]]
    assert bad["fit_error"].endswith("SINI = 1.0004") and math.isnan(bad["postfit_wrms_us"])
    assert any(w.startswith("fit failed: ") for w in bad["warnings"]) and math.isfinite(bad["prefit_wrms_us"])
    assert good["fit_error"] is None and math.isfinite(good["postfit_wrms_us"]) and good["nfit"] > 0
