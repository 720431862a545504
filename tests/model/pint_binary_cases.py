"""Shared helpers of the binary-model tests: PINT reference cases in tests/data/pint_binary/.

The files are made once by ``tools/make_pint_binary_reference.py`` (PINT 1.1.8, fake
barycentric TOAs; see its docstring); the tests never run PINT.
"""

import pathlib
import warnings

import numpy as np
import pytest

import jaxtiming  # noqa: F401  (enables float64)
from jaxtiming.constants import DAY_S

REF = pathlib.Path(__file__).resolve().parents[1] / "data" / "pint_binary"   # tests/data/pint_binary

#: The brief's bound for every model against PINT on the same TOAs.  PINT evaluates in 80-bit
#: longdouble, we in float64 with |t − epoch| ≤ 1e8 s: the orbit count's rounding (1e-16 of
#: ~700 orbits) is ~1e-13 of an orbit, ~2e-12 s of Roemer delay for A1 ≈ 20 lt-s.
PINT_TOL_S = 1e-9
#: Design-matrix columns vs central differences, relative to the column's largest value.
FD_RTOL = 1e-6


def load_case(name):
    path = REF / f"{name}.npz"
    if not path.is_file():
        pytest.skip(f"PINT reference {path} not found (make it with tools/make_pint_binary_reference.py)")
    z = np.load(path)
    return {k: (str(z[k]) if z[k].dtype.kind == "U" else z[k]) for k in z.files}


def parse_case_par(case):
    from jaxtiming.io.par import parse_par

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return parse_par(case["par"])


def our_binary_delay(case, **kw):
    """Our binary delay at PINT's TDBs minus PINT's delays before the binary [s]."""
    from jaxtiming.model.binary import binary_delay, binary_epoch_key, check_binary

    par = parse_case_par(case)
    keys = set(par.params) | set(par.epochs)
    model = check_binary(par.binary, keys)
    ei, ef = par.epochs[binary_epoch_key(model)]
    tt = ((case["tdb_int"] - ei).astype(np.float64) * DAY_S + (case["tdb_frac"] - ef) * DAY_S
          - case["delay_before_binary_s"])
    params = {k: v for k, v in par.params.items() if k != "NHARMS"}
    nharms = par.params.get("NHARMS")
    return np.asarray(binary_delay(tt, params, model=model,
                                   nharms=None if nharms is None else int(nharms), **kw))


def load_case_pulsar(case, tmp_path, fit=None):
    """Our :class:`~jaxtiming.pulsar.Pulsar` from the case's par and tim texts."""
    from jaxtiming.pulsar import load_pulsar

    (tmp_path / "case.par").write_text(case["par"])
    (tmp_path / "case.tim").write_text(case["tim"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(tmp_path / "case.par", tmp_path / "case.tim", fit=fit)


def residual_difference_s(case, psr):
    """Ours − PINT's time residuals [s], each with its mean removed (the codes' phase
    references differ by a constant: PINT's TZR TOA, our nearest pulse)."""
    ours = psr.residuals()
    pint = case["residual_s"]
    return (ours - ours.mean()) - (pint - pint.mean())


#: Parameters of the Shapiro delay only: differenced with the Roemer delay switched off (A1 = XDOT
#: = 0, in both the autodiff column and the differences), see :func:`max_fd_error`.
SHAPIRO_ONLY = frozenset({"M2", "SINI", "H3", "H4", "STIG"})


def max_fd_error(psr, names):
    """Largest |autodiff − central difference| / max|column| of the design-matrix columns
    ``names``.

    M = −∂r/∂p = ∂delay/∂p (1 + O(F1 t/F0 ~ 1e-9)), so the columns are compared with central
    differences of the delay function, each component differenced apart (each keeps its own
    rounding), with one Richardson step (h, h/2) removing the O(h²) term.  Steps: h moves the
    largest TOA by 1e-4 s, so the float64 floor — one ulp of the orbit count (~700 orbits:
    1e-13 of an orbit, ~1e-12 s of Roemer delay) — is 1e-8 of the column.  The Shapiro-only
    parameters (:data:`SHAPIRO_ONLY`) are nonlinear on scales much smaller than that (1 − SINI =
    2e-3; ς = H4/H3): for them h = 1e-5·|p| and the Roemer delay (which does not depend on them)
    is switched off in both the column and the differences, so that its rounding (~4e-16 s of a
    2-s delay) does not swamp the ~1e-12 s differences.
    """
    import jax

    from jaxtiming.model.timing import delays

    jdelays = jax.jit(delays, static_argnames="spec")
    quiet = dict(psr.params, A1=0.0, XDOT=0.0)
    groups = [(psr.params, [k for k in names if k not in SHAPIRO_ONLY]),
              (quiet, [k for k in names if k in SHAPIRO_ONLY])]
    out = {}
    for base, ks in groups:
        if not ks:
            continue
        M = psr.design_matrix(params=base, fit=("Offset", *ks))
        for i, k in enumerate(ks, start=1):
            col = M[:, i]
            h = 1e-5 * abs(base[k]) if k in SHAPIRO_ONLY else 1e-4 / np.max(np.abs(col))

            def central(hh):
                # float(): the parameters are Python floats, so the perturbed one stays weakly
                # typed like the others and every call hits jdelays' one compiled program
                up = dict(base, **{k: float(base[k] + hh)})
                dn = dict(base, **{k: float(base[k] - hh)})
                du, dd = jdelays(up, psr.data, spec=psr.spec), jdelays(dn, psr.data, spec=psr.spec)
                return sum(np.asarray(du[c]) - np.asarray(dd[c]) for c in du) / (up[k] - dn[k])

            fd = (4.0 * central(h / 2) - central(h)) / 3.0
            out[k] = float(np.max(np.abs(fd - col)) / np.max(np.abs(col)))
    return out
