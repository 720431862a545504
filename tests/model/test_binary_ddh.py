"""DDH binary (DD with H3/STIG, Freire & Wex 2010): PINT 1.1.8 reference, its identity with
DD, autodiff.  Reference case ``ddh`` (tests/data/pint_binary/): PB = 3.12 d over 1100 days
(≈ 350 orbits), ECC 0.3, OMDOT, PBDOT, A1DOT, GAMMA, H3 1.5 µs, STIG 0.7."""

import numpy as np

from jaxtiming.constants import T_SUN_S

from .pint_binary_cases import (
    FD_RTOL,
    load_case,
    load_case_pulsar,
    max_fd_error,
)


def test_ddh_is_dd_with_converted_shapiro_parameters():
    """DDH(H3, ς) = DD(M2 = H3/(ς³T☉), SINI = 2ς/(1 + ς²)) to the float64 floor (1e-15 s); the
    conversion itself against FW10 eqs. 12 and 20 written out by hand."""
    from jaxtiming.model.binary_dd import dd_delay
    from jaxtiming.model.binary_ddh import ddh_delay, ddh_shapiro_parameters

    tt = np.linspace(0.0, 3e7, 4001)
    p = {"PB": 3.1, "A1": 8.4, "ECC": 0.3, "OM": 40.5, "OMDOT": 4.3, "GAMMA": 1e-3,
         "H3": 1.5e-6, "STIG": 0.7}
    m2, s = ddh_shapiro_parameters(p)
    assert abs(s - 1.4 / 1.49) < 1e-15 and abs(m2 - 1.5e-6 / 0.343 / T_SUN_S) < 1e-12
    dd = {k: v for k, v in p.items() if k not in ("H3", "STIG")}
    np.testing.assert_allclose(np.asarray(ddh_delay(tt, p)), np.asarray(dd_delay(tt, {**dd, "M2": m2, "SINI": s})),
                               rtol=0, atol=1e-14)


def test_ddh_design_matrix_matches_central_differences(tmp_path):
    psr = load_case_pulsar(load_case("ddh"), tmp_path)
    names = ("PB", "PBDOT", "T0", "A1", "XDOT", "OM", "OMDOT", "ECC", "GAMMA", "H3", "STIG")
    err = max_fd_error(psr, names)
    print({k: f"{v:.1e}" for k, v in err.items()})
    assert max(err.values()) < FD_RTOL, err
