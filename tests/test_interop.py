"""Interop with enterprise: a simulated release written by ``inject --array`` is read by
enterprise (``enterprise.pulsar.Pulsar(par, tim, timing_package="pint")``, PINT underneath) and
gives the residuals and the noise likelihood jaxtiming gives.

Needs ``pip install '.[interop]'`` (enterprise-pulsar, pint-pulsar, skyfield-data, and six, which
enterprise 3.5.0 imports without declaring it; its ``scikit-sparse`` builds against SuiteSparse's
headers, ``apt-get install libsuitesparse-dev``).  ``.ci/run`` installs both where it can (root
and apt-get); elsewhere the module skips, saying why.  It takes ~20 s.  PINT runs offline with
the shared clock files and DE421 (``tools/pint_offline.py``); both codes use ``ephem="DE421"``
(the par files name DE430, which is not shipped).

What is compared, like with like:

* residuals — enterprise's ``psr.residuals`` are PINT's pre-fit ``Residuals(toas, model)
  .time_resids`` (weighted mean removed) sorted by barycentric time (``psr._isort``); ours are
  :meth:`jaxtiming.pulsar.Pulsar.residuals` of the same files (no mean removed) taken in that
  order.  The constant offset is arbitrary in both (a pre-fit phase reference), so the rms of the
  difference after removing its mean is compared: ≤ 10 ns (issue 18's bound; PINT and jaxtiming
  agree to ~0.1 ns on the NANOGrav 9-year pulsars, shared/reference/pint-offline.md);
* log-likelihood — enterprise's ``PTA.get_lnlikelihood`` of ``MeasurementNoise(efac,
  log10_t2equad)`` + ``EcorrKernelNoise(log10_ecorr)`` (by backend) + ``FourierBasisGP`` red noise
  (30 modes), every parameter a ``Constant`` set from the written ``noise.json``
  (``set_default_params``), against −½ rᵀC⁻¹r − ½ log det(2πC) with C the dense covariance of the
  :class:`~jaxtiming.noise.NoiseModel` that :func:`jaxtiming.noise.noise_from_json` reads from the
  same file (numpy Cholesky; enterprise uses Sherman–Morrison and Woodbury), both on enterprise's
  residual vector: ≤ 1e-12 relative (:data:`LNL_RTOL`; the two differ by round-off, ~1e-15).  The
  white + ECORR model is ours as bound to our pulsar (:func:`~jaxtiming.noise.noise_model_for`).
  With the red noise added (also at a 100× larger amplitude, where its term is not negligible)
  ours is bound both to enterprise's barycentric times, on which enterprise builds its Fourier
  basis, and to our own (the timing model's TDB times, which differ from them by up to the Roemer
  delay, ~10 min, against a 30-mode basis whose shortest period is ~T/30 ≥ 3 weeks).  A fresh PTA
  is built for each set of values: enterprise caches Φ and N by the values of the varying
  parameters, and with every parameter a ``Constant`` a second ``set_default_params`` would be
  served the first one's Φ.
"""

import importlib.util
import json
import pathlib
import sys

import numpy as np
import pytest

from conftest import DATA

if importlib.util.find_spec("enterprise") is None:
    pytest.skip("enterprise is not installed (pip install '.[interop]', which needs Debian's "
                "libsuitesparse-dev; .ci/run installs both where it can)", allow_module_level=True)

RELEASE = DATA / "NANOGrav_9yv1"
CLOCK = DATA / "clock"
#: issue 18's bound on the residuals (PINT and jaxtiming agree to ~0.1 ns on these pulsars)
RESIDUAL_RMS_NS = 10.0
#: the log-likelihood, like for like (the same residuals, the same white + ECORR model, the red
#: noise on enterprise's times): round-off, measured ≤ 8e-16 relative on the three pulsars.  A
#: model difference shows far above it: ECORR left out moves it by 9e-7 (J1949+3106), the TNEQ
#: instead of the T2EQUAD convention by 1e-8
LNL_RTOL = 1e-12
#: the same with our Fourier basis on the timing model's TDB times, which differ from
#: enterprise's barycentric times by up to the Roemer delay (~500 s, against a shortest basis
#: period ≥ 3 weeks): measured ≤ 1.5e-10 relative (the 100× red amplitude), bound 1e-8
OWN_TIMES_RTOL = 1e-8
#: Fourier modes of the red noise (the dictionary's ``fourier_modes``; enterprise's components)
NMODES = 30


@pytest.fixture(scope="module")
def ent():
    """enterprise, imported after PINT is set up offline (the shared clock files, DE421)."""
    if not RELEASE.is_dir():
        pytest.skip(f"shared data not found at {RELEASE}")
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))
    try:
        import pint_offline
    finally:
        sys.path.pop(0)
    try:
        import pint.logging

        pint.logging.setup(level="ERROR")
        pint_offline.setup(str(CLOCK))
        import enterprise.pulsar
        from enterprise.signals import gp_signals, parameter, selections, signal_base, utils, white_signals
    except ImportError as e:                # e.g. enterprise 3.5.0's undeclared ``six``
        pytest.skip(f"enterprise is installed but cannot be imported: {e}")
    return {"Pulsar": enterprise.pulsar.Pulsar, "gp": gp_signals, "parameter": parameter, "sel": selections,
            "base": signal_base, "utils": utils, "white": white_signals}


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """One realisation of the three smallest pulsars of NANOGrav 9-year (background + noise)."""
    from jaxtiming.cli import main
    from jaxtiming.impact.run import quick_pulsars

    names = quick_pulsars(RELEASE, 3)
    out = tmp_path_factory.mktemp("interop") / "sim"
    assert main(["inject", "--array", str(RELEASE), "--pulsars", ",".join(names), "--ephem", "DE421",
                 "--clock-dir", str(CLOCK), "--seed", "11", "-o", str(out)]) == 0
    return out, names


def _lnl_ours(r, C):
    L = np.linalg.cholesky(C)
    z = np.linalg.solve(L, r)
    return -0.5 * float(z @ z) - float(np.sum(np.log(np.diag(L)))) - 0.5 * len(r) * np.log(2 * np.pi)


def test_enterprise_reads_the_simulated_release(ent, release, record_property):
    import warnings

    from jaxtiming.noise import build_noise_model, noise_from_json, noise_model_for
    from jaxtiming.pulsar import load_pulsar

    out, names = release
    nd = json.loads((out / "noise.json").read_text())
    info = json.loads((out / "injection.json").read_text())
    assert info["noise_dictionary"]["fourier_modes"] == NMODES
    C_ = ent["parameter"].Constant
    sel = ent["sel"].Selection(ent["sel"].by_backend)
    white = (ent["white"].MeasurementNoise(efac=C_(), log10_t2equad=C_(), selection=sel)
             + ent["white"].EcorrKernelNoise(log10_ecorr=C_(), selection=sel, method="sherman-morrison"))
    red = ent["gp"].FourierBasisGP(spectrum=ent["utils"].powerlaw(log10_A=C_(), gamma=C_()), components=NMODES,
                                   name="red_noise")
    numbers = {}
    for name in names:
        par, tim = out / "real_0000" / f"{name}.par", out / "real_0000" / f"{name}.tim"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ep = ent["Pulsar"](str(par), str(tim), ephem="DE421", timing_package="pint")
            jp = load_pulsar(par, tim, ephem="DE421", clock_dir=CLOCK, noise=False)
        order = ep._isort                                       # enterprise's order of the file's TOAs
        assert ep.name == name and len(ep.residuals) == len(jp.toas)
        # the same TOAs: raw σ and backends as written (the noise model is in the dictionary)
        np.testing.assert_allclose(ep.toaerrs, np.asarray(jp.tim.error_us)[order] * 1e-6, rtol=1e-15, atol=0)
        assert list(ep.backend_flags) == [jp.tim.flags[i]["f"] for i in order]
        d = np.asarray(jp.residuals())[order] - ep.residuals
        rms_ns = float(np.std(d) * 1e9)
        assert rms_ns <= RESIDUAL_RMS_NS, (name, rms_ns)
        r = np.empty_like(ep.residuals)                          # enterprise's residuals, our order
        r[order] = ep.residuals
        spec = noise_from_json(nd, name, gw=False, nmodes=NMODES)
        # every enterprise parameter is a Constant; one that noise.json does not name stays None
        # and the likelihood raises, so the key names are checked too
        pta = ent["base"].PTA([white(ep)])
        assert pta.param_names == []
        pta.set_default_params(nd)
        lnl_white = float(pta.get_lnlikelihood({}))
        lnl_j = _lnl_ours(r, noise_model_for(jp, spec.replace(red=None)).covariance())
        rel_white = abs(lnl_white - lnl_j) / abs(lnl_j)
        assert rel_white <= LNL_RTOL, (name, lnl_white, lnl_j)
        # with the red noise: enterprise's Fourier basis is on its barycentric times (PINT's
        # get_barycentric_toas) over their span, jaxtiming's noise_model_for on the timing model's
        # TDB times; the dictionary's power law is compared on enterprise's times
        t_e = np.empty_like(ep.toas)
        t_e[order] = ep.toas
        t_j = np.asarray(jp.data["dt_hi"]) + np.asarray(jp.data["dt_lo"])
        dt = t_j - t_e
        tspan = float(ep.toas.max() - ep.toas.min())             # enterprise's T of the Fourier basis
        rel_red = []
        for boost in (0.0, 2.0):
            dic = {**nd, f"{name}_red_noise_log10_A": nd[f"{name}_red_noise_log10_A"] + boost}
            pta = ent["base"].PTA([(white + red)(ep)])          # a new one: enterprise caches Φ and N by
            pta.set_default_params(dic)                         # the varying parameters, here none
            lnl_e = float(pta.get_lnlikelihood({}))
            nm = build_noise_model(noise_from_json(dic, name, gw=False, nmodes=NMODES), t_s=t_e,
                                   sigma_s=np.asarray(jp.tim.error_us) * 1e-6, flags=jp.tim.flags,
                                   freq_mhz=np.asarray(jp.tim.freq_mhz), psr=name)
            lnl_j = _lnl_ours(r, nm.covariance())
            own = noise_model_for(jp, noise_from_json(dic, name, gw=False, nmodes=NMODES), tspan_s=tspan)
            lnl_own = _lnl_ours(r, own.covariance())
            rel_red.append((abs(lnl_e - lnl_j) / abs(lnl_j), abs(lnl_e - lnl_own) / abs(lnl_own)))
            assert rel_red[-1][0] <= LNL_RTOL, (name, boost, lnl_e, lnl_j)
            assert rel_red[-1][1] <= OWN_TIMES_RTOL, (name, boost, lnl_e, lnl_own)
        numbers[name] = {"ntoa": len(r), "residual_rms_diff_ns": rms_ns, "residual_mean_diff_ns": float(d.mean() * 1e9),
                         "lnl_white_ecorr": lnl_white, "lnl_rel_diff_white_ecorr": rel_white,
                         "lnl_rel_diff_white_ecorr_red (enterprise times, ours)": rel_red[0],
                         "lnl_rel_diff_red_x100 (enterprise times, ours)": rel_red[1],
                         "basis_time_offset_spread_s": float(np.ptp(dt))}
    record_property("interop", json.dumps(numbers))
    print(json.dumps(numbers, indent=1))
