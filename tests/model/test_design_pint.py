"""Design matrix against PINT 1.1.8's stored matrices (independent reference).

PX, PMRA, PMDEC are compared with PINT's finite-difference matrix (PINT's analytic columns
leave out the DDK Kopeikin terms), to ≤ 1e-4 of the column's largest value (PINT's FD noise
floor is ~1e-5–9e-5, README of pint_reference); every other column with PINT's analytic matrix
to ≤ 1e-5 (the analytic columns are exact up to PINT's longdouble arithmetic).  Both
deviations are printed for every column (run with ``-s`` to see the table).
"""

import json
import warnings

import numpy as np
import pytest

from conftest import PINT_REF

FD_COLUMNS = {"PX", "PMRA", "PMDEC"}
TOL_FD = 1e-4
TOL_ANALYTIC = 1e-5


def _load(case):
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(PINT_REF / f"{case}.input.par", PINT_REF / f"{case}.tim")
    M = np.load(PINT_REF / f"{case}_designmatrix.npy")
    Mfd = np.load(PINT_REF / f"{case}_designmatrix_fd.npy")
    cols = [c["name"] for c in json.loads((PINT_REF / f"{case}_designmatrix_columns.json").read_text())]
    cols = ["XDOT" if c == "A1DOT" else c for c in cols]   # PINT renames XDOT to A1DOT
    return psr, M, Mfd, cols


@pytest.mark.parametrize("case", ["J0437_like", "J1713_like"])
def test_design_matrix_matches_pint(case, shared_data):
    psr, M, Mfd, cols = _load(case)
    Mj = psr.design_matrix(fit=tuple(cols))
    assert Mj.shape == M.shape
    failures = []
    print(f"\n{case}: column  max|ours−PINT analytic|/max  max|ours−PINT FD|/max")
    for i, k in enumerate(cols):
        da = np.max(np.abs(Mj[:, i] - M[:, i])) / np.max(np.abs(M[:, i]))
        dfd = np.max(np.abs(Mj[:, i] - Mfd[:, i])) / np.max(np.abs(Mfd[:, i]))
        print(f"  {k:7s} {da:.2e} {dfd:.2e}")
        if k in FD_COLUMNS:
            if dfd > TOL_FD:
                failures.append((k, "fd", dfd))
        elif da > TOL_ANALYTIC:
            failures.append((k, "analytic", da))
    assert not failures, failures


@pytest.mark.parametrize("case", ["J0437_like", "J1713_like"])
def test_delays_match_pint_components(case, shared_data):
    """Each delay component against PINT's stored one, given PINT's TOAs: ≤ 10 ns each and in
    total (our barycentring differs from PINT's by < 1 ns of TDB and < 1 mm)."""
    from jaxtiming.model.timing import delays

    psr, *_ = _load(case)
    t = np.load(PINT_REF / f"{case}_toas.npz")
    D = {k: np.asarray(v) for k, v in delays(psr.params, psr.data, spec=psr.spec).items()}
    pairs = {"astrometry": "delay_Astrometry_solar_system_geometric_delay_s",
             "solar_shapiro": "delay_SolarSystemShapiro_solar_system_shapiro_delay_s",
             "dispersion": "delay_DispersionDM_constant_dispersion_delay_s",
             "binary": "delay_PulsarBinary_binarymodel_delay_s"}
    for k, ref in pairs.items():
        assert np.max(np.abs(D[k] - t[ref])) < 10e-9, k
    assert np.max(np.abs(sum(D.values()) - t["total_delay_s"])) < 10e-9
