"""NANOGrav 12.5-year narrowband GLS fits against PINT 1.1.8's ``GLSFitter``: three pulsars with red noise.

PINT's one linearised step (``GLSFitter.fit_toas(maxiter=1)``, the par file's noise: T2EFAC/T2EQUAD,
ECORR, RNAMP/RNIDX → PLRedNoise with 30 modes; DE440 in both programs; equatorial coordinates) is
stored in ``tests/data/pint_gls_ng12/`` by ``tools/make_pint_wideband_reference.py --narrowband``.
Our ``fit(psr, fitter="gls")`` (the par file's noise) must give every offset within
``TOL_DP_SIGMA`` = 0.01 of PINT's formal error, every formal error within ``TOL_ERR`` = 1 % and the
linearised χ² within ``TOL_CHI2`` = 0.1 % (the issue's levels, as for the 9-year release in
``tests/fit/test_gls.py``).  F0 is compared as the exact step: the stored Δp is PINT's longdouble
difference, ours the exact sum of the steps (``FitResult.offsets``), so no output rounding enters.

All three (J1853+1303 ELL1H 3544 TOAs, B1855+09 ELL1 6464, J1747-4036 isolated 7572) run under
``JAXTIMING_SLOW=1``; the default run checks the references are present.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from conftest import TEST_DATA

from .ng12 import ng12_pulsar

REF = TEST_DATA / "pint_gls_ng12"
NAMES = sorted(p.stem for p in REF.glob("*.npz"))
#: none in the default run (each loads and GLS-fits thousands of TOAs, ~25 s): the GLS algebra
#: against PINT's GLSFitter is checked there on the 9-year B1855+09 and B1937+21
#: (tests/fit/test_gls.py); these three run under JAXTIMING_SLOW=1
DEFAULT = ()
TOL_DP_SIGMA = 0.01
TOL_ERR = 0.01
TOL_CHI2 = 1e-3



def test_reference_files_present():
    assert len(NAMES) >= 3, NAMES
    assert sum(p.stat().st_size for p in REF.iterdir()) < 2_000_000


@pytest.mark.parametrize("name", [n if n in DEFAULT else pytest.param(n, marks=pytest.mark.slow) for n in NAMES])
def test_narrowband_gls_step_matches_pint_glsfitter(name, ng12):
    from jaxtiming.fit import fit
    from jaxtiming.io.par import canonical_key

    psr = ng12_pulsar(f"{name}_nb", ng12["clock"], ng12["ephem"])
    ref = np.load(REF / f"{name}.npz")
    assert bool(ref["red_noise"]) and len(psr.toas) == int(ref["ntoa"])
    names = [canonical_key(str(k)) for k in ref["names"]]
    assert set(names) == set(psr.fit_names) - {"Offset"}, set(names) ^ (set(psr.fit_names) - {"Offset"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = fit(psr, fitter="gls")
    idx = {k: i for i, k in enumerate(res.names)}
    dp = np.array([res.offsets[idx[k]] for k in names])
    err = np.array([res.formal_error[idx[k]] for k in names])
    dsig = np.abs(dp - ref["dp"]) / ref["err"]
    derr = np.abs(err / ref["err"] - 1)
    dchi = abs(res.chi2_linearised / float(ref["chi2"]) - 1)
    print(f"\n{name} ({ref['binary']}): {len(names)} parameters, {len(psr.toas)} TOAs; max |Δp − PINT|/σ "
          f"{dsig.max():.2g} ({names[int(np.argmax(dsig))]}), max |σ/σ_PINT − 1| {derr.max():.2g} "
          f"({names[int(np.argmax(derr))]}), χ² {res.chi2_linearised:.3f} vs {float(ref['chi2']):.3f} ({dchi:.2g})")
    assert dsig.max() <= TOL_DP_SIGMA
    assert derr.max() <= TOL_ERR
    assert dchi <= TOL_CHI2
