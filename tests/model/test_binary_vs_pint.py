"""Every new binary model against PINT 1.1.8 on PINT-made fake TOAs (tests/data/pint_binary/, made
by tools/make_pint_binary_reference.py): the binary delay at PINT's binary-model times, and the
residuals end to end (par and tim text → residuals, means removed), each within PINT_TOL_S (1 ns).
Cases: ELL1 with PB and with FB0–FB2; ELL1H with H3 alone, H3+H4, H3+STIG; BT at e = 0.8; DDH."""

import numpy as np
import pytest

from .pint_binary_cases import PINT_TOL_S, load_case, load_case_pulsar, our_binary_delay, residual_difference_s

#: reference case → the model our reader selects for it
CASES = {"ell1": "ELL1", "ell1_fb": "ELL1", "ell1h_h3": "ELL1H", "ell1h_h4": "ELL1H", "ell1h_stig": "ELL1H",
         "bt": "BT", "ddh": "DDH"}


@pytest.mark.parametrize("name", CASES)
def test_binary_delay_matches_pint(name):
    """Our delay at PINT's binary-model times against PINT's ``binarymodel_delay``."""
    case = load_case(name)
    d = our_binary_delay(case) - case["binary_delay_s"]
    print(name, f"max |Δ| = {np.max(np.abs(d)):.2e} s")
    assert np.max(np.abs(d)) < PINT_TOL_S


@pytest.mark.parametrize("name", CASES)
def test_residuals_match_pint(name, tmp_path):
    case = load_case(name)
    psr = load_case_pulsar(case, tmp_path)
    assert psr.spec.binary == CASES[name]
    d = residual_difference_s(case, psr)
    print(name, f"rms {np.std(d):.2e} s, max {np.max(np.abs(d)):.2e} s")
    assert np.max(np.abs(d)) < PINT_TOL_S
