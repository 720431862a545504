"""Wideband pulsars in the Monte-Carlo sweep and the exact prediction: the joint fit of both blocks.

A wideband pulsar's data are the stack [time residuals; DM residuals] (``jaxtiming.fit.fit``); the
background delays the pulses and leaves the measured DMs alone, so its basis is zero on the DM rows
(:meth:`jaxtiming.predict.GWBTruth.with_dm_rows`, the sweep kernel's ``gw_mask``), while the noise
draws include the DM measurements' white noise (:func:`jaxtiming.noise.stack_dm_rows`).

* the plane-wave sweep's error ratios equal the exact Gaussian prediction P C Pᵀ within
  ``Z_MAX`` Monte-Carlo standard errors (ratio/√(2R), :func:`~jaxtiming.montecarlo.mc_ratio_error`;
  ``Z_MAX`` = 4: over ~7 parameters a false alarm is < 1e-3), for WLS and for GLS with red noise;
* the fast path (Chebyshev expansion) and the direct path (explicit residuals at every row) give
  the same offsets for the same draws to ``PATH_RTOL`` (the expansion's 1e-12 truncation);
* the direct path's background is zero on the DM rows.

The pulsar is the synthetic wideband one of ``tests/pulsar/test_wideband_load.py`` (120 TOAs).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tests.pulsar.test_wideband_load import PAR, _tim

Z_MAX = 4.0
PATH_RTOL = 1e-8
AMPLITUDE = 3e-13
R = 1000
FIT = ("RAJ", "DECJ", "F0", "F1", "DM", "DMJUMP1")


@pytest.fixture(scope="module")
def psr(tmp_path_factory):
    from jaxtiming.pulsar import load_pulsar

    d = tmp_path_factory.mktemp("wb_sweep")
    (d / "p.par").write_text(PAR + "RNAMP 0.3\nRNIDX -3.0\n")
    (d / "p.tim").write_text(_tim(n=120))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(d / "p.par", d / "p.tim").with_fit(FIT)


def _noise(psr, source):
    from jaxtiming.noise import noise_model_for, resolve_noise

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return noise_model_for(psr, resolve_noise(source, psr, nmodes=10))


@pytest.mark.parametrize("fitter, source", [("wls", "white"), ("gls", "par")])
def test_wideband_sweep_equals_exact_prediction(psr, fitter, source):
    from jaxtiming.montecarlo import SweepConfig, mc_ratio_error, sweep
    from jaxtiming.predict import predict_fit_from_pulsar

    nm = _noise(psr, source)
    assert ("red" in nm.components()) == (source == "par")
    pr = predict_fit_from_pulsar(psr, [AMPLITUDE], nm, fitter=fitter, pulsar_term=False)[0]
    cfg = SweepConfig(amplitudes=(AMPLITUDE,), realisations=R, sources=1000, fitter=fitter, pulsar_term=False,
                      noise=None if fitter == "wls" else source)
    out = sweep(psr, cfg, noise=None if fitter == "wls" else nm)
    assert np.allclose(out["formal_error"][0, 0], pr.formal_error, rtol=1e-9)
    mc = out["offset"][0].std(axis=0) / pr.formal_error
    z = (mc - pr.ratio) / mc_ratio_error(pr.ratio, R)
    print(f"\n{fitter}: predicted {np.round(pr.ratio, 3)}, sweep {np.round(mc, 3)}, z {np.round(z, 2)}")
    assert np.abs(z).max() < Z_MAX, z
    assert pr.ratio[:5].max() > 3          # the background matters here: the check is not vacuous


def test_wideband_fast_and_direct_paths_agree_and_dm_rows_carry_no_background(psr):
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.montecarlo._kernel import build_gls_kernel, direct_residuals, source_sinusoids
    from jaxtiming.noise import stack_dm_rows

    base = dict(amplitudes=(AMPLITUDE,), realisations=64, sources=200, pulsar_term=False, white=False)
    fast = sweep(psr, SweepConfig(**base))
    direct = sweep(psr, SweepConfig(**base, path="direct"))
    scale = np.abs(fast["offset"]).max(axis=(0, 1))
    assert np.all(np.abs(direct["offset"] - fast["offset"]) <= PATH_RTOL * scale)
    # the kernel's explicit background is zero on the DM rows
    n = len(psr.toas)
    _, _, M, Md = psr.wideband_blocks()
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    kern = build_gls_kernel(np.vstack([M, Md]), stack_dm_rows(_noise(psr, "white"), psr.dm_sigma),
                            np.concatenate([t, t]), (1e-9, 1e-7), dist_m=0.0,
                            gw_rows=np.arange(2 * n) < n)
    rng = np.random.default_rng(0)
    u, g = rng.uniform(size=(2, 3, 50)), rng.normal(size=(2, 50))
    from jaxtiming.gwb.spectra import as_spectrum

    amp, w, psi = source_sinusoids(u, g, AMPLITUDE, band=kern.band, spectrum=as_spectrum("powerlaw").shape(),
                                   dist_m=kern.dist_m,
                                   pulsar_term=False, n_sources=50, poly_sine=True)
    R_ = np.asarray(direct_residuals(kern, amp, w, psi))
    assert np.all(R_[:, n:] == 0) and np.abs(R_[:, :n]).max() > 0
