"""Absolute phase: the TZR TOA's phase is subtracted (Tempo2/PINT ``AbsPhase``).

On the J0437-like DDK pulsar of the shared PINT reference (no TZR keys of its own) with
``TZRMJD`` set to one of its TOAs (same site and frequency): that TOA's residual is 0 before
any mean is removed (up to the spin phase's rounding, ~1e-9 cycles); moving TZRMJD by one pulse
period changes no residual; the design matrix, which now carries the TZR's own derivative (a
constant row subtracted), equals central finite differences (1e-6 of the larger of the column and
the TOA's own relative-phase column) and differs from the
relative-phase matrix by exactly one constant row per column.
"""

import warnings
from dataclasses import replace

import jax
import numpy as np
import pytest

from conftest import PINT_REF

TOL = 1e-6
K = 17          # the TOA used as TZR


def _load(par):
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(par, PINT_REF / "J0437_like.tim")


def _with_tzr(base, mjd_int, mjd_frac):
    tim = base.tim
    par = replace(base.par, epochs={**base.par.epochs, "TZRMJD": (int(mjd_int), float(mjd_frac))},
                  params={**base.par.params, "TZRFRQ": float(tim.freq_mhz[K])},
                  settings={**base.par.settings, "TZRSITE": str(tim.site[K])})
    return _load(par)


@pytest.fixture(scope="module")
def pulsars(shared_data):
    base = _load(PINT_REF / "J0437_like.input.par")
    tim = base.tim
    return base, _with_tzr(base, tim.mjd_int[K], tim.mjd_frac[K])


def test_without_tzr_keys_phase_is_relative(pulsars):
    base, _ = pulsars
    assert "tzr" not in base.data


def test_tzr_toa_residual_is_zero(pulsars):
    _, psr = pulsars
    assert "tzr" in psr.data
    r = psr.residuals()
    assert abs(r[K]) < 1e-9 / psr.params["F0"] * 10, r[K]          # ≲ 1e-8 cycles
    # the other residuals only move by one constant (the TZR phase), modulo whole pulses
    base = pulsars[0].residuals()
    d = (r - base) * psr.params["F0"]
    d = d - d[K]
    assert np.max(np.abs(d - np.round(d))) < 1e-8


def test_moving_tzr_by_one_period_changes_nothing(pulsars):
    base, psr = pulsars
    tim = base.tim
    # one period later at the barycentre is one period later at the site to < 1e-4 of it (the
    # Roemer delay's rate is ≤ 1e-4): the TZR phase moves by one cycle, within ~1e-4 cycles; use
    # the exact topocentric period instead: shift by P/(1 + dDelay/dt) ≈ P, checked below
    p_days = 1.0 / psr.params["F0"] / 86400.0
    moved = _with_tzr(base, tim.mjd_int[K], tim.mjd_frac[K] + p_days)
    d = (moved.residuals() - psr.residuals()) * psr.params["F0"]
    assert np.ptp(d) < 1e-8, np.ptp(d)        # every residual moves by one constant (spin rounding ~4e-9)
    assert abs(d[0]) < 2e-4                              # ... the Doppler factor's fraction of a cycle
    assert np.array_equal(np.round(d), np.zeros_like(d))


def test_design_matrix_equals_finite_differences(pulsars):
    """Central differences, one Richardson step, as ``test_design_fd.py``: of φ(TOA) − φ(TZR)
    with the pulse numbers held for the spin columns, of the delays at the TOAs minus the delays
    at the TZR TOA for the others (each component differenced on its own: phase-level
    differences of the tiny KIN/KOM columns sit on the ~1e-9-cycle rounding)."""
    from jaxtiming.model.timing import delays, phase

    delays = jax.jit(delays, static_argnames="spec")    # one program for every step, not op by op
    phase = jax.jit(phase, static_argnames="spec")
    tz = {k: v for k, v in pulsars[1].data.items() if k != "tzr"}
    tz.update(pulsars[1].data["tzr"])

    def delay_diff(up, dn, data):
        du, dd = delays(up, data, spec=psr.spec), delays(dn, data, spec=psr.spec)
        return sum(np.asarray(du[c]) - np.asarray(dd[c]) for c in du)

    _, psr = pulsars
    M = psr.design_matrix()
    big0, small0 = phase(psr.params, psr.data, spec=psr.spec)
    n0 = np.round(np.asarray(big0) + np.asarray(small0))
    f0 = psr.params["F0"]

    def r(p):
        big, small = phase(p, psr.data, spec=psr.spec)
        return ((np.asarray(big) - n0) + np.asarray(small) - p["Offset"]) / f0

    # steps from the relative-phase columns (the TOA's own shift): a column of φ(TOA) − φ(TZR)
    # can be far smaller (DM at one frequency: the Doppler part only), and a step sized on it
    # would move the binary's time by ~1 s, where the O(h⁴) term shows
    R = replace(psr, data={k: v for k, v in psr.data.items() if k != "tzr"}).design_matrix()
    worst = {}
    for i, k in enumerate(psr.fit_names):
        col = M[:, i]
        h = 1e-4 / np.max(np.abs(R[:, i]))
        if k in ("KIN", "KOM"):
            h = min(h, 0.5)

        def central(hh):
            # float(): the perturbed parameter stays weakly typed like the others (one program)
            up = dict(psr.params, **{k: float(psr.params[k] + hh)})
            dn = dict(psr.params, **{k: float(psr.params[k] - hh)})
            if k in ("Offset", "F0", "F1", "F2"):
                return -(r(up) - r(dn)) / (up[k] - dn[k])
            return (delay_diff(up, dn, psr.data) - delay_diff(up, dn, tz)) / (up[k] - dn[k])

        fd = (4.0 * central(h / 2) - central(h)) / 3.0
        # relative to the TOA's own column (R): φ(TOA) − φ(TZR) cancels to ~1e-4 of it for DM at
        # one frequency (measured: 1.8e-4 of that small difference column, 4e-8 of R's)
        worst[k] = float(np.max(np.abs(fd - col)) / max(np.max(np.abs(col)), np.max(np.abs(R[:, i]))))
    print({k: f"{v:.1e}" for k, v in worst.items()})
    bad = {k: v for k, v in worst.items() if v > TOL}
    assert not bad, bad


def test_design_matrix_differs_from_relative_by_a_constant_row(pulsars):
    _, psr = pulsars
    rel = replace(psr, data={k: v for k, v in psr.data.items() if k != "tzr"})
    M, R = psr.design_matrix(), rel.design_matrix()
    d = M - R
    scale = np.max(np.abs(R), axis=0)
    assert np.max(np.abs(d - d[K]) / scale) < 1e-9
    assert np.max(np.abs(M[K, 1:]) / scale[1:]) < 1e-9      # the TZR TOA's own row is 0 (but Offset's 1/F0)
    # the shared (padded) layout carries the TZR row too
    S = psr.design_matrix(shared=True)
    assert np.max(np.abs(S - M) / scale) < 1e-12
