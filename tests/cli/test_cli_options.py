"""Command-line options: ``--pulsar`` wherever ``--par/--tim`` is accepted, no abbreviated
options, and the one ``--noise`` rule (absent = ``par``; ``white`` = the TOA uncertainties)."""

import json

import numpy as np
import pytest

from jaxtiming.cli import main

SHORT = "J1713+0747_NANOGrav_11yv0_short/J1713+0747_NANOGrav_11yv0_short"


def _json(capsys, argv):
    capsys.readouterr()
    assert main(argv) == 0, argv
    return json.loads(capsys.readouterr().out)


def test_fit_pulsar_json_is_the_library_fit(capsys):
    from jaxtiming.fit import fit
    from jaxtiming.simulate.builtin import builtin_pulsar

    got = _json(capsys, ["fit", "--pulsar", "J1713+0747", "--json"])
    want = fit(builtin_pulsar("J1713+0747")).to_dict()
    assert got == json.loads(json.dumps(want))
    assert got["fitter"] == "wls" and len(got["parameters"]) > 5
    assert all(p["formal_error"] > 0 for p in got["parameters"].values())


def test_inject_pulsar_writes_the_library_residuals(tmp_path, capsys):
    from jaxtiming.montecarlo import inject_residuals
    from jaxtiming.simulate.builtin import builtin_pulsar

    out = tmp_path / "x.npz"
    assert main(["inject", "--pulsar", "J0437-4715", "--amplitude", "1e-14", "--sources", "50", "--seed", "3",
                 "-o", str(out)]) == 0
    psr = builtin_pulsar("J0437-4715")
    res, _ = inject_residuals(psr, 1e-14, sources=50, seed=3)
    with np.load(out) as f:
        assert f["residuals"].shape == (1, len(psr.toas))
        np.testing.assert_array_equal(f["residuals"], res)
        assert np.std(f["residuals"]) > 0


@pytest.mark.parametrize("argv, bad", [
    (["inject", "--pulsa", "J0437-4715", "-o", "{tmp}/x.npz"], "--pulsa"),
    (["sweep", "--pulsar", "J1713+0747", "--real", "10", "-o", "{tmp}/x.nc"], "--real"),
    (["fit", "--puls", "J1713+0747", "--json"], "--puls"),
])
def test_abbreviated_options_are_refused(argv, bad, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"unrecognized arguments: {bad}" in err, err
    assert list(tmp_path.iterdir()) == []


def test_noise_absent_is_par(shared_data, capsys):
    base = ["fit", "--par", str(shared_data / (SHORT + ".gls.par")), "--tim", str(shared_data / (SHORT + ".tim")),
            "--fitter", "gls", "--json"]
    absent = _json(capsys, base)
    par = _json(capsys, base + ["--noise", "par"])
    white = _json(capsys, base + ["--noise", "white"])
    assert absent == par and absent["noise"] == "par"
    assert white["noise"] == "white"
    # the par file's noise keys (EFAC/EQUAD, ECORR, red noise) are what absent means: not white alone
    assert abs(absent["chi2"] - white["chi2"]) > 1e-3 * white["chi2"]
    assert absent["parameters"].keys() == white["parameters"].keys()


@pytest.mark.parametrize("name", ["J0437-4715", "J1713+0747"])
def test_predict_noise_white_is_the_default_on_builtin_pulsars(name, capsys):
    from jaxtiming.predict import predict_from_pulsar
    from jaxtiming.simulate.builtin import builtin_pulsar

    base = ["predict", "--pulsar", name, "--amplitudes", "1e-15,1e-14", "--json"]
    default = _json(capsys, base)
    white = _json(capsys, base + ["--noise", "white"])
    assert default == white
    pr = predict_from_pulsar(builtin_pulsar(name), np.array([1e-15, 1e-14]))
    ratio = np.asarray(pr["ratio"])
    for i, k in enumerate(builtin_pulsar(name).fit_names):
        np.testing.assert_allclose(default["parameters"][k]["ratio"], ratio[:, i], rtol=1e-12)
    assert all(r[1] > r[0] for r in (p["ratio"] for p in default["parameters"].values()))
