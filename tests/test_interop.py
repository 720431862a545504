"""Interop with enterprise: a simulated release written by ``inject --array`` is read by
enterprise and gives the data and the noise likelihood jaxtiming gives — as par + tim files
(``enterprise.pulsar.Pulsar(par, tim, timing_package="pint")``, PINT underneath) and as Feather
files (``inject --array … --format feather``, read by ``enterprise.pulsar.Pulsar("PSR.feather")``,
which is ``FeatherPulsar.read_feather``).

Needs ``pip install '.[interop]'`` (enterprise-pulsar, pint-pulsar, skyfield-data, and six, which
enterprise 3.5.0 imports without declaring it; its ``scikit-sparse`` builds against SuiteSparse's
headers, ``apt-get install libsuitesparse-dev``).  ``.ci/run`` installs both where it can (root
and apt-get); elsewhere the module skips, saying why.  It takes ~40 s on two cores, ~6 s of it
the Feather half.  PINT runs offline with the shared clock files and DE421
(``tools/pint_offline.py``); both codes use ``ephem="DE421"`` (the par files name DE430, which
is not shipped).  Both releases are one realisation of the same three pulsars, written with the
same seed and options.

What is compared for the par/tim release, like with like:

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
  same file (a dense Cholesky factor; enterprise uses Sherman–Morrison and Woodbury), both on
  enterprise's residual vector: ≤ 1e-12 relative (:data:`LNL_RTOL`; the two differ by round-off,
  ~1e-15).  The white + ECORR model is ours as bound to our pulsar
  (:func:`~jaxtiming.noise.noise_model_for`).
  With the red noise added (also at a 100× larger amplitude, where its term is not negligible)
  ours is bound both to enterprise's barycentric times, on which enterprise builds its Fourier
  basis, and to our own (the timing model's TDB times, which differ from them by up to the Roemer
  delay, ~10 min, against a 30-mode basis whose shortest period is ~T/30 ≥ 3 weeks).  A fresh PTA
  is built for each set of values: enterprise caches Φ and N by the values of the varying
  parameters, and with every parameter a ``Constant`` a second ``set_default_params`` would be
  served the first one's Φ.

What is compared for the Feather release:

* the data — every attribute ``FeatherPulsar`` sets (``toas``, ``stoas``, ``toaerrs``,
  ``residuals``, ``freqs``, ``backend_flags``, ``flags``, ``Mmat``, ``sunssb``, ``pos_t``,
  ``planetssb``, ``name``, ``pos``, ``phi``, ``theta``, ``pdist``, ``dm``, ``dmx``,
  ``noisedict``) against :func:`jaxtiming.io.feather.read_feather` of the same file: identical
  (the float arrays bit for bit, NaN included).  Both keep the file's row order (enterprise's
  ``FeatherPulsar`` computes ``_isort`` but does not apply it; the files are in tim order, not
  time order).  The metadata keys enterprise looks for and jaxtiming does not write
  (:data:`FEATHER_NOT_WRITTEN`: ``telescope``, ``fitpars``, ``setpars``, ``_pdist``; enterprise
  prints a line for each missing metadata key) are named, so that one written later is compared
  too.  The file's ``noisedict`` is the pulsar's entries of the written ``noise.json``;
* log-likelihood — the same enterprise PTA (white + ECORR + 30-mode red noise, every parameter a
  ``Constant`` from the file's ``noisedict``) built on the ``FeatherPulsar``, against −½ rᵀC⁻¹r −
  ½ log det(2πC) with C the dense covariance of the noise model jaxtiming builds from the file
  (:func:`jaxtiming.noise.feather.feather_noise_model`, the one
  :func:`jaxtiming.release.feather_members.feather_member` binds), r the file's residuals: ≤
  :data:`LNL_RTOL` relative, at the dictionary's red amplitude and 100× it.  Both build the
  Fourier basis on the file's ``toas`` over their span (checked: our basis times are
  enterprise's ``psr.toas`` bit for bit), so here the red noise is like for like too.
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
#: instead of the T2EQUAD convention by 1e-8.  The Feather files: measured ≤ 6.4e-16 relative
#: (J1949+3106); ECORR left out moves it by ≥ 1.3e-6 (J1949+3106; 0.32 for J1923+2515), our red
#: basis on the site times ``stoas`` instead of ``toas`` by ≥ 2.5e-11 at 100× the red amplitude
LNL_RTOL = 1e-12
#: the same with our Fourier basis on the timing model's TDB times, which differ from
#: enterprise's barycentric times by up to the Roemer delay (~500 s, against a shortest basis
#: period ≥ 3 weeks): measured ≤ 1.5e-10 relative (the 100× red amplitude), bound 1e-8
OWN_TIMES_RTOL = 1e-8
#: Fourier modes of the red noise (the dictionary's ``fourier_modes``; enterprise's components)
NMODES = 30
#: the attributes enterprise's ``FeatherPulsar.read_feather`` looks for that jaxtiming's Feather
#: files do not carry: the ``telescope`` column and the ``fitpars``, ``setpars``, ``_pdist``
#: metadata (nor do the shared NANOGrav 15-year and EPTA DR2 Feather files)
FEATHER_NOT_WRITTEN = {"telescope", "fitpars", "setpars", "_pdist"}
#: enterprise's FeatherPulsar name → jaxtiming's FeatherPulsar field (the arrays)
FEATHER_ARRAYS = {"toas": "toas_s", "stoas": "stoas_s", "toaerrs": "toaerrs_s", "residuals": "residuals_s",
                  "freqs": "freqs_mhz", "Mmat": "Mmat", "sunssb": "sunssb", "pos_t": "pos_t",
                  "planetssb": "planetssb", "pos": "pos"}
#: the metadata, compared with ==
FEATHER_META = ("name", "phi", "theta", "pdist", "dm", "dmx", "noisedict")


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
    return {"Pulsar": enterprise.pulsar.Pulsar, "FeatherPulsar": enterprise.pulsar.FeatherPulsar, "gp": gp_signals,
            "parameter": parameter, "sel": selections, "base": signal_base, "utils": utils, "white": white_signals}


def _inject(tmp_path_factory, *fmt):
    """One realisation of the three smallest pulsars of NANOGrav 9-year (background + noise)."""
    from jaxtiming.cli import main
    from jaxtiming.impact.run import quick_pulsars

    names = quick_pulsars(RELEASE, 3)
    out = tmp_path_factory.mktemp("interop") / "sim"
    assert main(["inject", "--array", str(RELEASE), "--pulsars", ",".join(names), "--ephem", "DE421",
                 "--clock-dir", str(CLOCK), "--seed", "11", "-o", str(out), *fmt]) == 0
    return out, names


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """The simulated release as par + tim files."""
    return _inject(tmp_path_factory)


@pytest.fixture(scope="module")
def feather_release(tmp_path_factory):
    """The same simulated release (same pulsars, seed and options) as Feather files."""
    return _inject(tmp_path_factory, "--format", "feather")


def _enterprise_signals(ent):
    """enterprise's white (MeasurementNoise efac + log10_t2equad, EcorrKernelNoise) and red-noise
    (FourierBasisGP power law, :data:`NMODES` modes) signals by backend, every parameter a Constant."""
    C_ = ent["parameter"].Constant
    sel = ent["sel"].Selection(ent["sel"].by_backend)
    white = (ent["white"].MeasurementNoise(efac=C_(), log10_t2equad=C_(), selection=sel)
             + ent["white"].EcorrKernelNoise(log10_ecorr=C_(), selection=sel, method="sherman-morrison"))
    red = ent["gp"].FourierBasisGP(spectrum=ent["utils"].powerlaw(log10_A=C_(), gamma=C_()), components=NMODES,
                                   name="red_noise")
    return white, red


def _lnl_ours(r, C):
    from scipy.linalg import cholesky, solve_triangular

    L = cholesky(C, lower=True, check_finite=False)
    z = solve_triangular(L, r, lower=True, check_finite=False)
    return -0.5 * float(z @ z) - float(np.sum(np.log(np.diag(L)))) - 0.5 * len(r) * np.log(2 * np.pi)


def _bits(x):
    """The bit patterns of a float64 array (NaN payloads and the sign of zero included)."""
    a = np.ascontiguousarray(x)
    assert a.dtype == np.float64, a.dtype
    return a.view(np.uint64)


def test_enterprise_reads_the_simulated_release(ent, release, record_property):
    import warnings

    from jaxtiming.noise import build_noise_model, noise_from_json, noise_model_for
    from jaxtiming.pulsar import load_pulsar

    out, names = release
    nd = json.loads((out / "noise.json").read_text())
    info = json.loads((out / "injection.json").read_text())
    assert info["noise_dictionary"]["fourier_modes"] == NMODES
    white, red = _enterprise_signals(ent)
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


def test_enterprise_reads_the_simulated_feather_release(ent, feather_release, record_property):
    import contextlib
    import dataclasses
    import io
    import warnings

    from jaxtiming.io.feather import read_feather
    from jaxtiming.noise import NoiseWarning
    from jaxtiming.noise.feather import feather_noise_model

    out, names = feather_release
    nd = json.loads((out / "noise.json").read_text())
    FP = ent["FeatherPulsar"]
    looked_for = (set(FP.columns) | set(FP.vector_columns) | set(FP.tensor_columns) | set(FP.metadata)
                  | {"flags", "noisedict"})
    compared = set(FEATHER_ARRAYS) | set(FEATHER_META) | {"backend_flags", "flags"}
    white, red = _enterprise_signals(ent)
    numbers = {}
    for name in names:
        path = out / "real_0000" / f"{name}.feather"
        with contextlib.redirect_stdout(io.StringIO()):       # a line per metadata key it does not find
            ep = ent["Pulsar"](str(path))
        jf = read_feather(path)
        assert isinstance(ep, FP)
        # every attribute enterprise set is compared below; what it looked for and did not find is
        # what the files do not carry
        have = set(vars(ep)) - {"_isort", "_iisort"}
        assert have == compared, (name, have ^ compared)
        assert looked_for - have == FEATHER_NOT_WRITTEN, (name, looked_for - have)
        for e, j in FEATHER_ARRAYS.items():
            np.testing.assert_array_equal(_bits(getattr(ep, e)), _bits(getattr(jf, j)), err_msg=f"{name}: {e}")
        np.testing.assert_array_equal(ep.backend_flags, jf.backend_flags, err_msg=name)
        assert list(ep.flags) == list(jf.flags), name
        for k in jf.flags:
            np.testing.assert_array_equal(ep.flags[k], jf.flags[k], err_msg=f"{name}: flags_{k}")
        for k in FEATHER_META:
            assert getattr(ep, k) == getattr(jf, k), (name, k)
        # the file's noise dictionary is the pulsar's part of the release's, red noise included
        assert ep.noisedict == {k: v for k, v in nd.items() if k.startswith(name + "_")}
        assert f"{name}_red_noise_log10_A" in ep.noisedict

        rel = []
        for boost in (0.0, 2.0):
            key = f"{name}_red_noise_log10_A"
            dic = {**ep.noisedict, key: ep.noisedict[key] + boost}
            pta = ent["base"].PTA([(white + red)(ep)])          # a new one: enterprise caches Φ and N
            assert pta.param_names == []
            pta.set_default_params(dic)
            lnl_e = float(pta.get_lnlikelihood({}))
            with warnings.catch_warnings():                     # every key of the dictionary modelled
                warnings.simplefilter("error", NoiseWarning)
                nm = feather_noise_model(dataclasses.replace(jf, noisedict=dic))
            assert nm.components() == ("white", "ecorr", "red"), name
            # our Fourier basis on enterprise's times (psr.toas) over their span
            np.testing.assert_array_equal(_bits(nm.t_s), _bits(ep.toas), err_msg=name)
            assert nm.tspan_s == float(ep.toas.max() - ep.toas.min())
            lnl_j = _lnl_ours(ep.residuals, nm.covariance())
            rel.append(abs(lnl_e - lnl_j) / abs(lnl_j))
            assert rel[-1] <= LNL_RTOL, (name, boost, lnl_e, lnl_j)
        numbers[name] = {"ntoa": len(ep.toas), "lnl": lnl_e, "lnl_rel_diff_red": rel[0],
                         "lnl_rel_diff_red_x100": rel[1]}
    record_property("interop_feather", json.dumps(numbers))
    print(json.dumps(numbers, indent=1))
