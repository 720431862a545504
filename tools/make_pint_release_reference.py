"""PINT 1.1.8 reference outputs for the whole NANOGrav 9-year release (+ the J1713+0747 11-yr excerpt).

Regenerate (minutes; not run by CI; needs ``pint-pulsar`` 1.1.8 and ``skyfield-data``)::

    PYTHONPATH=. .venv/bin/python tools/make_pint_release_reference.py \\
        --data /work/shared/data --out tests/data/pint_release

PINT runs offline exactly as ``shared/reference/pint-offline.md`` says: astropy's bundled IERS
tables, the DE421 SPK kernel of ``skyfield-data``, the tempo2 clock files of ``data/clock``
(Arecibo/GBT → GPS → UTC, ``TT(BIPMyyyy)`` from ``tai2tt_bipmyyyy.clk``).

Ephemeris: the 9-year par files name ``EPHEM DE430`` (not DE421 as the data README says), which
is not on these machines; the J1713+0747 11-yr excerpt names ``EPHEM DE421``.  Every data set is
run with ``ephem="DE421"`` (for the 9-year sets an explicit substitution; the jaxtiming side must
pass ``ephem="DE421"`` too).  Clock: the 9-year par files say ``CLK TT(BIPM2015)``, the excerpt
``TT(BIPM2015)``; both are read from ``tai2tt_bipm2015.clk``.

Per data set, one ``NAME.npz`` (``np.savez_compressed``) holding

* ``mjd`` (N,) float64: PINT's site-arrival MJD (UTC) of each TOA, to match the order;
  ``freq_mhz``, ``error_us`` (N,): the tim file's frequency and uncertainty (before noise scaling);
* ``resid_s`` (N,) float64: PINT's pre-fit time residuals [s], ``Residuals(toas, model,
  subtract_mean=False)`` (no mean removed; phase relative to the par file's TZR TOA);
* ``binary``: the par file's BINARY (``"none"`` for isolated pulsars);
* ``postfit_wrms_us``, ``prefit_wrms_us``, ``postfit_chi2``, ``fit_dof``, ``fit_params``: one
  ``WLSFitter.fit_toas(maxiter=1)`` on the par file's fitted parameters, with the release's white
  noise: ``efac-<f>`` → ``T2EFAC -f <f>``, ``equad-<f>`` (log10 s) → ``T2EQUAD -f <f>`` [µs]
  (PINT's ``ScaleToaError``: σ' = EFAC·√(σ² + EQUAD²), Tempo2's T2EQUAD sense; ECORR and red
  noise are left out of a WLS fit).  The J1713 excerpt keeps its par file's own T2EFAC/T2EQUAD.
  Where PINT's fit fails (J1741+1351: the linearised step takes SINI above 1 and PINT refuses to
  evaluate the new model), ``postfit_wrms_us`` is NaN and ``fit_error`` holds PINT's message;
* ``pint_load_s``, ``pint_fit_s``: PINT's wall-clock times for ``get_model_and_toas`` and the fit;
* for the design-matrix pulsars (:data:`DESIGN_PULSARS`): ``design`` (N, k) **float32** (ample for
  a 1e-5-relative check: float32 keeps 6e-8), ``design_names``, ``design_units``: PINT's
  ``designmatrix`` of the non-DMX columns, computed on ``model.as_ICRS()`` so that the astrometric
  columns are RAJ/DECJ/PMRA/PMDEC like ours (the release's par files are ecliptic).  For the DDK
  excerpt, ``design_fd`` (N, 3) float32 holds central finite differences of PINT's phase for
  PX, PMRA, PMDEC (PINT's analytic columns leave out the Kopeikin terms).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

DESIGN_PULSARS = ("J1909-3744", "J1614-2230", "B1855+09", "J1640+2224", "B1937+21", "J1713+0747")
J1713 = "J1713+0747_NANOGrav_11yv0_short"


def setup_pint_offline(clock_dir):
    """PINT without network, as /work/shared/reference/pint-offline.md prescribes (tools/pint_offline.py)."""
    import sys

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import pint_offline

    pint_offline.setup(str(clock_dir))


def noise_lines(noise_file) -> list[str]:
    """``T2EFAC``/``T2EQUAD`` par lines from a release ``PSR_noise.txt`` (EQUAD log10 s → µs)."""
    out = []
    for line in pathlib.Path(noise_file).read_text().splitlines():
        parts = line.split()
        if len(parts) != 2:
            continue
        key, val = parts
        if key.startswith("efac-"):
            out.append(f"T2EFAC -f {key[5:]} {float(val)!r}")
        elif key.startswith("equad-"):
            out.append(f"T2EQUAD -f {key[6:]} {10.0 ** float(val) * 1e6!r}")
    return out


def datasets(data):
    """(name, par, tim, noise file or None) for the 31 data sets, sorted by name."""
    ng = pathlib.Path(data) / "NANOGrav_9yv1"
    out = []
    for par in sorted(ng.glob("*_NANOGrav_9yv1.gls.par")):
        psr = par.name.split("_")[0]
        out.append((psr, par, ng / f"{psr}_NANOGrav_9yv1.tim", ng / f"{psr}_noise.txt"))
    d = pathlib.Path(data) / J1713
    out.append(("J1713+0747", d / f"{J1713}.gls.par", d / f"{J1713}.tim", None))
    return out


def fd_columns(model, toas, names, rel_shift_s=1e-6):
    """Central finite differences of PINT's phase, −Δφ/(2h)/F0 (PINT's design-matrix sign and
    units), h chosen so that the largest TOA shift is ``rel_shift_s`` (from the analytic column),
    and at most half the parameter's value (a 1 µs shift is ~1 mas of PX, more than J1713's
    0.82 mas: no step across zero, where DDK's distance 1/PX changes sign).  The phase is
    relative (``abs_phase=False``): the TZR term would add the TZR TOA's own derivative, a
    constant, to every row (measured: a 97 % error in the PX column)."""
    import copy

    M, cols, _ = model.designmatrix(toas)
    f0 = float(model.F0.value)
    out = []
    for k in names:
        j = cols.index(k)
        h = rel_shift_s / float(np.max(np.abs(M[:, j])))
        v = float(getattr(model, k).value)
        if v != 0.0:                # never step across zero (PX: DDK's distance 1/PX changes sign)
            h = min(h, 0.5 * abs(v))
        ph = []
        for s in (+1, -1):
            m = copy.deepcopy(model)
            p = getattr(m, k)
            p.value = p.value + s * h
            ph.append(m.phase(toas, abs_phase=False))   # no TZR term: it would add a constant
        d = (ph[0].int - ph[1].int).value.astype(np.longdouble) + (ph[0].frac - ph[1].frac).value
        out.append(-np.asarray(d / (2 * h) / f0, dtype=np.float64))
    return np.stack(out, axis=1)


def one(name, par, tim, noise, out_dir):
    import pint.fitter
    import pint.models
    import pint.residuals

    text = pathlib.Path(par).read_text()
    if noise is not None:
        text += "\n" + "\n".join(noise_lines(noise)) + "\n"
    with tempfile.NamedTemporaryFile("w", suffix=".par", delete=False) as fh:
        fh.write(text)
        tmp = fh.name
    try:
        t0 = time.perf_counter()
        model, toas = pint.models.get_model_and_toas(tmp, str(tim), ephem="DE421")
        t_load = time.perf_counter() - t0
    finally:
        os.unlink(tmp)
    res = {"mjd": np.asarray(toas.get_mjds().value, dtype=np.float64),
           "freq_mhz": np.asarray(toas.table["freq"], dtype=np.float64),
           "error_us": np.asarray(toas.table["error"], dtype=np.float64),
           "resid_s": np.asarray(pint.residuals.Residuals(toas, model, subtract_mean=False)
                                 .time_resids.to_value("s"), dtype=np.float64),
           "binary": np.array(model.BINARY.value if "BINARY" in model.params and model.BINARY.value else "none")}
    pre = pint.residuals.Residuals(toas, model)
    res.update(prefit_wrms_us=pre.rms_weighted().to_value("us"), pint_load_s=t_load,
               fit_params=np.array(list(model.free_params)))
    t0 = time.perf_counter()
    f = pint.fitter.WLSFitter(toas, model)
    try:
        f.fit_toas(maxiter=1)
        res.update(postfit_wrms_us=f.resids.rms_weighted().to_value("us"),
                   postfit_chi2=float(f.resids.chi2), fit_dof=int(f.resids.dof))
    except Exception as e:          # e.g. J1741+1351: the step takes SINI above 1 (PINT refuses)
        res.update(postfit_wrms_us=np.nan, fit_error=np.array(f"{type(e).__name__}: {e}"))
    res["pint_fit_s"] = time.perf_counter() - t0
    # after the fit: PINT caches per-TOA quantities on the TOAs, and the finite differences
    # below evaluate shifted models on them (measured: the fit's wrms moved by 3e-7 otherwise)
    if name in DESIGN_PULSARS:
        icrs = model.as_ICRS()
        M, cols, units = icrs.designmatrix(toas)
        keep = [i for i, c in enumerate(cols) if not c.startswith("DMX_")]
        res["design"] = np.asarray(M[:, keep], dtype=np.float32)
        res["design_names"] = np.array([cols[i] for i in keep])
        res["design_units"] = np.array([str(units[i]) for i in keep])
        # columns whose PINT analytic form is incomplete, compared with PINT's finite differences
        # instead: DDK's PX/PMRA/PMDEC (no Kopeikin terms), ELL1's PB/TASC/PBDOT (measured: PINT's
        # analytic columns 4.4e-4 (J1909-3744) and 1.8e-3/4.3e-3 (J1614-2230) off its own finite
        # differences, which our autodiff columns match to 1.6e-5)
        fd_keys = {"DDK": ("PX", "PMRA", "PMDEC"), "ELL1": ("PB", "TASC", "PBDOT"),
                   "ELL1H": ("PB", "TASC", "PBDOT")}.get(res["binary"], ())
        fdn = [k for k in fd_keys if k in cols]
        if fdn:
            res["design_fd"] = np.asarray(fd_columns(icrs, toas, fdn), dtype=np.float32)
            res["design_fd_names"] = np.array(fdn)
    np.savez_compressed(pathlib.Path(out_dir) / f"{name}.npz", **res)
    return {"pulsar": name, "binary": str(res["binary"]), "ntoa": len(res["mjd"]),
            "postfit_wrms_us": float(res["postfit_wrms_us"]), "load_s": t_load, "fit_s": res["pint_fit_s"],
            "fit_error": str(res.get("fit_error", ""))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="/work/shared/data")
    ap.add_argument("--out", default="tests/data/pint_release")
    ap.add_argument("--only", nargs="*", help="pulsar names (default: all 31)")
    ap.add_argument("--skip-existing", action="store_true", help="keep data sets already in --out")
    a = ap.parse_args(argv)
    setup_pint_offline(pathlib.Path(a.data) / "clock")
    import pint
    import pint.logging

    pint.logging.setup(level="WARNING")

    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = []
    for name, par, tim, noise in datasets(a.data):
        if (a.only and name not in a.only) or (a.skip_existing and (out / f"{name}.npz").is_file()):
            continue
        row = one(name, par, tim, noise, out)
        print(json.dumps(row), flush=True)
    for f in sorted(out.glob("*.npz")):
        z = np.load(f)
        summary.append({"pulsar": f.stem, "binary": str(z["binary"]), "ntoa": len(z["mjd"]),
                        "postfit_wrms_us": float(z["postfit_wrms_us"]), "pint_load_s": float(z["pint_load_s"]),
                        "pint_fit_s": float(z["pint_fit_s"]),
                        "fit_error": str(z["fit_error"]) if "fit_error" in z.files else ""})
    meta = {"pint": pint.__version__, "python": sys.version.split()[0], "numpy": np.__version__,
            "ephem": "DE421 (skyfield-data de421.bsp)", "datasets": summary}
    (out / "summary.json").write_text(json.dumps(meta, indent=1) + "\n")


if __name__ == "__main__":
    main()
