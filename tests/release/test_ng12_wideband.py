"""NANOGrav 12.5-year wideband data against PINT 1.1.8: DM residuals and the joint fit.

PINT's outputs are stored in ``tests/data/pint_wideband/`` by ``tools/make_pint_wideband_reference.py``
(PINT offline, DE440 for the par files' DE436 in both programs, the release's clock files over the
shared tempo2 chain, the model in equatorial coordinates); this file never runs PINT.

* DM residuals (measured ``-pp_dm`` − model DM: DM, DMX, −DMJUMP) equal PINT's
  ``WidebandTOAResiduals.dm.resids`` to ``DM_TOL`` = 1e-6 pc cm⁻³ (the issue's bound; both are
  sums of the par file's values at double precision, so they agree to ~1e-12 in fact);
  the scaled DM uncertainties (DMEQUAD, then DMEFAC) to ``SIGMA_RTOL`` = 1e-12 relative.
* One linearised joint step (GLS with the par file's red noise, or white where it has none) equals
  ``WidebandTOAFitter.fit_toas(maxiter=1)``: every offset within ``TOL_DP_SIGMA`` = 0.01 of
  PINT's formal error, every formal error within ``TOL_ERR`` = 1 %, χ² within ``TOL_CHI2`` = 0.1 %
  (the issue's acceptance levels, those of the narrowband GLS comparison in ``tests/fit/test_gls.py``).

The default run checks the DM residuals of an ELL1 binary with red noise (B1855+09) and a DD binary
(J1640+2224) and the joint fit of the first; the rest (the other fits, J0030+0451 isolated with red
noise, J1909-3744 ELL1 with red noise, B1953+29 DD) run under ``JAXTIMING_SLOW=1``.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import TEST_DATA

from .ng12 import ng12_pulsar

REF = TEST_DATA / "pint_wideband"
NAMES = sorted(p.stem for p in REF.glob("*.npz"))
#: the default run: DM residuals of an ELL1 (with red noise) and a DD binary, the joint fit of the first
DEFAULT = ("B1855+09", "J1640+2224")
DEFAULT_FIT = ("B1855+09",)
DM_TOL = 1e-6
SIGMA_RTOL = 1e-12
TOL_DP_SIGMA = 0.01
TOL_ERR = 0.01
TOL_CHI2 = 1e-3
#: pre-fit time residuals, as for the narrowband sets (tests/release/test_ng12_pint.py)
RMS_TOL_S = 1e-9



def _cases(default=DEFAULT):
    return [n if n in default else pytest.param(n, marks=pytest.mark.slow) for n in NAMES]




def test_reference_files_present():
    assert set(DEFAULT) <= set(NAMES), f"stored references in {REF}: {NAMES}"
    assert sum(p.stat().st_size for p in REF.iterdir()) < 2_000_000


@pytest.mark.parametrize("name", _cases())
def test_dm_residuals_match_pint(name, ng12):
    psr = ng12_pulsar(f"{name}_wb", ng12["clock"], ng12["ephem"])
    ref = np.load(REF / f"{name}.npz")
    assert psr.is_wideband and len(psr.toas) == len(ref["mjd"])
    assert np.max(np.abs(psr.tim.mjd - ref["mjd"])) * 86400 < 1.0            # same TOAs, same order
    d = psr.dm_residuals() - ref["dm_resid"]
    print(f"\n{name}: DM residuals max |ours - PINT| {np.max(np.abs(d)):.3g} pc cm^-3 "
          f"(rms of the residuals {np.std(ref['dm_resid']):.3g})")
    assert np.max(np.abs(d)) <= DM_TOL
    assert np.allclose(psr.dm_sigma, ref["dm_sigma"], rtol=SIGMA_RTOL, atol=0)
    t = psr.residuals() - ref["time_resid_s"]
    assert np.sqrt(np.mean((t - t.mean()) ** 2)) <= RMS_TOL_S


@pytest.mark.parametrize("name", _cases(DEFAULT_FIT))
def test_joint_fit_step_matches_pint_widebandtoafitter(name, ng12):
    from jaxtiming.fit import fit

    psr = ng12_pulsar(f"{name}_wb", ng12["clock"], ng12["ephem"])
    ref = np.load(REF / f"{name}.npz")
    from jaxtiming.io.par import canonical_key

    names = [canonical_key(str(k)) for k in ref["names"]]      # PINT's A1DOT is our XDOT
    assert set(names) == set(psr.fit_names) - {"Offset"}, set(names) ^ (set(psr.fit_names) - {"Offset"})
    res = fit(psr, fitter="gls")            # the par file's noise: red where RNAMP, else white
    idx = {k: i for i, k in enumerate(res.names)}
    dp = np.array([res.offsets[idx[k]] for k in names])
    err = np.array([res.formal_error[idx[k]] for k in names])
    dsig = np.abs(dp - ref["dp"]) / ref["err"]
    derr = np.abs(err / ref["err"] - 1)
    dchi = abs(res.chi2_linearised / float(ref["chi2"]) - 1)        # fit_toas returns the linearised χ²
    worst = names[int(np.argmax(dsig))]
    print(f"\n{name} ({ref['binary']}, red noise {bool(ref['red_noise'])}): {len(names)} parameters; "
          f"max |Δp − PINT|/σ {dsig.max():.2g} ({worst}), max |σ/σ_PINT − 1| {derr.max():.2g} "
          f"({names[int(np.argmax(derr))]}), χ² {res.chi2_linearised:.4f} vs {float(ref['chi2']):.4f} ({dchi:.2g})")
    assert res.dof == 2 * len(psr.toas) - len(res.names)
    assert dsig.max() <= TOL_DP_SIGMA, (worst, dsig.max())
    assert derr.max() <= TOL_ERR
    assert dchi <= TOL_CHI2
