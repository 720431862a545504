"""``jaxtiming inject`` and the comparison of the two generators through the real fit."""

import json
import warnings

import numpy as np
import pytest

from conftest import PINT_REF, std_and_se


def test_inject_npz_and_tim(tmp_path, shared_data):
    from jaxtiming.cli import main
    from jaxtiming.pulsar import load_pulsar

    par, tim = PINT_REF / "J1713_like.input.par", PINT_REF / "J1713_like.tim"
    npz = tmp_path / "g.npz"
    assert main(["inject", "--par", str(par), "--tim", str(tim), "--amplitude", "1e-14",
                 "--realisations", "3", "--seed", "4", "-o", str(npz)]) == 0
    z = np.load(npz)
    assert z["residuals"].shape == (3, 392) and z["mjd_tdb"].shape == (392,)
    assert json.loads(str(z["config"]))["seed"] == 4
    assert np.allclose(z["residuals"].mean(axis=1), 0.0, atol=1e-15)
    out = tmp_path / "g.tim"
    assert main(["inject", "--par", str(par), "--tim", str(tim), "--amplitude", "1e-14",
                 "--seed", "4", "-o", str(out)]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = load_pulsar(par, tim).residuals()
        after = load_pulsar(par, out).residuals()
    # the shift of the arrival times comes back as residual up to the Doppler factor (|v/c| < 1e-4)
    diff = (after - before) - z["residuals"][0]
    assert np.max(np.abs(diff)) < 2e-4 * np.max(np.abs(z["residuals"][0])) + 1e-11


def test_inject_rejects_bad_output(tmp_path, capsys, shared_data):
    from jaxtiming.cli import main

    par, tim = PINT_REF / "J1713_like.input.par", PINT_REF / "J1713_like.tim"
    assert main(["inject", "--par", str(par), "--tim", str(tim), "--amplitude", "1e-14",
                 "-o", str(tmp_path / "x.txt")]) == 2


@pytest.mark.slow
def test_generators_agree_on_fitted_parameters_of_j0437():
    """Plane-wave (GWbkgrd) and Gaussian Fourier realisations of the same spectrum, fitted with
    J0437-4715's full model on the built-in schedule: the spreads of F0, F1, PX and PMRA agree
    within 4 combined standard errors (Monte-Carlo error, kurtosis-aware)."""
    from jaxtiming.fit import wls_factor
    from jaxtiming.montecarlo import inject_residuals
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J0437-4715")
    P = np.asarray(wls_factor(psr.design_matrix(), psr.sigma_s).P)
    names = list(psr.fit_names)
    cols = [names.index(k) for k in ("F0", "F1", "PX", "PMRA")]
    n = 3000
    rp, _ = inject_residuals(psr, 1e-14, realisations=n, seed=1, generator="planewave")
    rf, _ = inject_residuals(psr, 1e-14, realisations=n, seed=2, generator="fourier")
    sp, ep = std_and_se((rp @ P.T)[:, cols])
    sf, ef = std_and_se((rf @ P.T)[:, cols])
    z = (sp - sf) / np.sqrt(ep**2 + ef**2)
    print("\nstd ratio planewave/fourier (F0, F1, PX, PMRA):", np.round(sp / sf, 3), "z:", np.round(z, 2))
    assert np.all(np.abs(z) < 4), z


@pytest.mark.parametrize("generator", ["planewave", "fourier"])
def test_inject_and_sweep_draw_the_same_backgrounds(generator):
    """One random-number convention: the residuals ``inject_residuals(seed=S)`` returns, fitted by
    the sweep's own linear fit, give the offsets ``sweep(seed=S)`` reports (direct path, no white
    noise) for every realisation, at the first amplitude and — with ``common_random`` — at the
    others.  Tolerance: both are the same float64 sums in a different order (1e-9 of the spread)."""
    from jaxtiming.fit import wls_factor
    from jaxtiming.montecarlo import SweepConfig, inject_residuals, sweep
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J1713+0747")
    amps = (1e-14, 3e-14)
    cfg = SweepConfig(amplitudes=amps, realisations=60, sources=40, generator=generator, white=False,
                      path="direct", seed=7, common_random=True, n_freqs=30)
    out = sweep(psr, cfg, workers=1)
    P = np.asarray(wls_factor(psr.design_matrix(), psr.sigma_s).P)
    for ia, a in enumerate(amps):
        r, _ = inject_residuals(psr, a, realisations=60, sources=40, generator=generator, seed=7, n_freqs=30)
        dp = r @ P.T
        spread = out["offset"][ia].std(axis=0)
        np.testing.assert_allclose(dp, out["offset"][ia], rtol=0, atol=1e-9 * spread.max())
        assert np.all(np.abs(dp - out["offset"][ia]) <= 1e-9 * spread)
