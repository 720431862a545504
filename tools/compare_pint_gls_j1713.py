"""The J1713+0747 converged-GLS table of docs/pint.md: jaxtiming beside PINT 1.1.8.

Reads ``tests/data/pint_gls/J1713+0747.npz`` (tools/make_pint_gls_reference.py), fits the
excerpt with ``gls_fit(maxiter=40)`` from the par values and prints, per parameter (the DMX and
FD blocks summarised by their largest entry), our value and formal error and PINT's offsets
from it in PINT's σ for each PINT fit, then the objective χ² at every solution::

    PYTHONPATH=. python tools/compare_pint_gls_j1713.py /work/shared/data
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

STEM = "J1713+0747_NANOGrav_11yv0_short"
REF = Path(__file__).resolve().parents[1] / "tests" / "data" / "pint_gls" / "J1713+0747.npz"
RUNS = ("default", "tight", "gn_analytic", "gn_fd")


def main(data):
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxtiming.fit import gls_fit
    from jaxtiming.noise import noise_from_par, noise_model_for
    from jaxtiming.pulsar import load_pulsar

    ref = dict(np.load(REF))
    names = [str(n) for n in ref["names"]]
    d = Path(data) / STEM
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = load_pulsar(d / f"{STEM}.gls.par", d / f"{STEM}.tim", clock_dir=Path(data) / "clock", ephem="DE421")
    nm = noise_model_for(p, noise_from_par(p.par))
    res = gls_fit(p, nm, maxiter=40)
    j = [res.names.index(k) for k in names]
    ours, err = res.offsets[j], res.formal_error[j]

    def chi2_at(off):
        par = {**p.params, **{k: p.params[k] + float(o) for k, o in zip(names, off)}, "Offset": 0.0}
        lost = (p.params["F0"] - par["F0"]) + float(off[names.index("F0")])
        q = replace(p, params=par, data={**p.data, "f0_lo": np.float64(float(p.data.get("f0_lo", 0.0)) + lost)})
        return gls_fit(q, nm, fit=("Offset",)).chi2

    print(f"jaxtiming: {res.iterations} Gauss–Newton steps, converged {res.converged}, χ² {res.chi2:.4f}")
    head = ("| parameter | ours | σ ours | " + " | ".join(f"PINT {r} − ours [σ]" for r in RUNS)
            + " | σ ours/PINT gn_fd − 1 |")
    print(head)
    print("|" + " --- |" * (head.count("|") - 1))
    groups = {}
    for i, k in enumerate(names):
        groups.setdefault("DMX_*" if k.startswith("DMX_") else "FD1–FD5" if k[:2] == "FD" else k, []).append(i)
    for g, ii in groups.items():
        dz = {r: (ref[f"{r}_dp"][ii] - ours[ii]) / ref[f"{r}_err"][ii] for r in RUNS}
        de = err[ii] / ref["gn_fd_err"][ii] - 1
        if len(ii) == 1:
            i = ii[0]
            val = f"{p.params[names[i]] + ours[i]:.12g}"
            print(f"| {g} | {val} | {err[i]:.3g} | " + " | ".join(f"{dz[r][0]:+.4f}" for r in RUNS)
                  + f" | {de[0]:+.1e} |")
        else:
            print(f"| {g} (largest) | — | — | " + " | ".join(f"{dz[r][np.argmax(np.abs(dz[r]))]:+.4f}" for r in RUNS)
                  + f" | {de[np.argmax(np.abs(de))]:+.1e} |")
    print("objective χ² (our model, offset marginalised): ours "
          f"{chi2_at(ours):.5f}, " + ", ".join(f"PINT {r} {chi2_at(ref[f'{r}_dp']):.5f}" for r in RUNS))
    # the objective's rounding scatter (~2e-3) averaged down: 16 evaluations 1e-9 σ apart
    rng = np.random.default_rng(1)

    def mean_chi2(off):
        v = [chi2_at(off + 1e-9 * err * rng.standard_normal(len(err))) for _ in range(16)]
        return np.mean(v), np.std(v) / np.sqrt(len(v))

    cinv = np.linalg.inv(np.asarray(res.factor.cov)[np.ix_(j, j)])
    for r, off in [("ours", ours)] + [(r, ref[f"{r}_dp"]) for r in RUNS]:
        m, se = mean_chi2(off)
        exc = float((off - ours) @ cinv @ (off - ours))
        print(f"  {r}: mean χ² {m:.5f} ± {se:.5f}; quadratic excess over ours δᵀΣ⁻¹δ {exc:.2e}")
    print("PINT's own χ²: " + ", ".join(f"{r} {float(ref[f'{r}_chi2']):.5f}" for r in RUNS))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data")
