"""Autodiff design-matrix columns against central finite differences of our own residual
function, and transform invariance (jit = eager) of the design matrix.

Spin columns are differenced at the phase level (phase minus fixed pulse numbers, good to
~1e-9 cycles ~ 1e-11 s), all others at the level of the delay function, each component's
difference kept separately (rounding ~1e-16 of the component).  Steps move the largest TOA by
1e-4 s, so the rounding floor is ~1e-7 of the column for the spin terms and far lower for the
delays; one Richardson step removes the O(h^2) truncation.  The bound is the issue's 1e-6 of
the column's largest value.
"""

import warnings

import jax
import numpy as np
import pytest

from conftest import PINT_REF

TOL = 1e-6


@pytest.fixture(scope="module")
def psr():
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(PINT_REF / "J0437_like.input.par", PINT_REF / "J0437_like.tim")


def _residual_cycles_free(psr):
    """Residual without the nearest-integer wrap: phase minus the reference pulse numbers."""
    from jaxtiming.model.timing import phase

    phase = jax.jit(phase, static_argnames="spec")      # one program for every step, not op by op
    big0, small0 = phase(psr.params, psr.data, spec=psr.spec)
    n0 = np.round(np.asarray(big0) + np.asarray(small0))

    def r(p):
        big, small = phase(p, psr.data, spec=psr.spec)
        return ((big - n0) + small - p["Offset"]) / psr.params["F0"]

    return r


SPIN = {"Offset", "F0", "F1", "F2"}


def _jit_delays(params, data, *, spec):
    from jaxtiming.model.timing import delays

    return jax.jit(delays, static_argnames="spec")(params, data, spec=spec)


def _delay_difference(psr, up, dn):
    """Σ_c [D_c(up) − D_c(dn)] over the delay components c: each difference keeps the
    rounding of its own component (the binary delay is ~3 s, the Roemer delay ~500 s)."""
    du = _jit_delays(up, psr.data, spec=psr.spec)
    dd = _jit_delays(dn, psr.data, spec=psr.spec)
    return sum(np.asarray(du[c]) - np.asarray(dd[c]) for c in du)


def test_autodiff_equals_central_differences(psr, shared_data):
    """Spin columns: differences of the phase; every other column: differences of the delay
    function (M = +∂delay/∂p up to the spin-down factor 1 + F1·t/F0 = 1 − O(1e-9)).  Steps move
    the largest TOA by 1e-4 s, capped at 0.5° for KIN/KOM (tiny columns, curvature ~0.1 rad);
    one Richardson step (h, h/2) removes the O(h²) truncation term."""
    names = psr.fit_names
    M = psr.design_matrix()
    r = _residual_cycles_free(psr)
    worst = {}
    for i, k in enumerate(names):
        col = M[:, i]
        h = 1e-4 / np.max(np.abs(col))
        if k in ("KIN", "KOM"):
            h = min(h, 0.5)

        def central(hh):
            # float(): the parameters are Python floats; the perturbed one stays weakly typed
            # like the others, so every step runs the same compiled program
            up = dict(psr.params, **{k: float(psr.params[k] + hh)})
            dn = dict(psr.params, **{k: float(psr.params[k] - hh)})
            step = up[k] - dn[k]          # the step actually taken (F0 + h rounds to a float)
            if k in SPIN:
                return -(np.asarray(r(up)) - np.asarray(r(dn))) / step
            return _delay_difference(psr, up, dn) / step

        fd = (4.0 * central(h / 2) - central(h)) / 3.0
        worst[k] = np.max(np.abs(fd - col)) / np.max(np.abs(col))
    bad = {k: v for k, v in worst.items() if v > TOL}
    print({k: f"{v:.1e}" for k, v in worst.items()})
    assert not bad, bad


def test_design_matrix_jit_equals_eager(psr, shared_data):
    from jaxtiming.model.timing import residuals

    fit = psr.fit_names
    sub = {k: psr.params[k] for k in fit}
    with jax.disable_jit():
        jac = jax.jacfwd(lambda q: residuals({**psr.params, **q}, psr.data, spec=psr.spec))(sub)
    eager = -np.stack([np.asarray(jac[k]) for k in fit], axis=1)
    jitted = psr.design_matrix()
    scale = np.max(np.abs(jitted), axis=0)
    assert np.max(np.abs(eager - jitted) / scale) < 1e-12
