"""``jaxtiming design``: the timing model's design matrix (autodiff, PINT's sign M = −∂r/∂p) of
one pulsar, with its columns, units, TOA times and uncertainties and the unscaled formal errors,
written to an ``.npz`` file."""

from __future__ import annotations

import numpy as np

from jaxtiming.cli.common import add_clock, add_target, fit_list, output_file
from jaxtiming.fit import formal_errors, wls_factor
from jaxtiming.simulate import load_target

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("design", help="design matrix (autodiff) to an .npz file")
    add_target(p)
    p.add_argument("-o", "--output", required=True)
    add_clock(p)
    p.set_defaults(func=run)
    return p


def run(a):
    output_file(a.output, ".npz")
    psr, _ = load_target(a.pulsar, a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=fit_list(a.fit))
    M = psr.design_matrix()
    fe = np.asarray(formal_errors(wls_factor(M, psr.sigma_s)))
    np.savez(a.output, matrix=M.astype(np.float64), columns=np.array(psr.fit_names),
             units=np.array([f"s/({u})" if u else "s" for u in psr.column_units()]),
             mjd_tdb=psr.toas.tdb_mjd, error_s=psr.toas.error_us * 1e-6, formal_error=fe)
    print(f"wrote design matrix {M.shape[0]} × {M.shape[1]} ({', '.join(psr.fit_names)}) to {a.output}")
