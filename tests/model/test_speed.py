"""The shared compiled layout of the fit (jaxtiming.model.layout) changes no number.

``Pulsar.fit`` runs the model in a padded, vectorised layout so that pulsars of one binary model
and TOA bucket share one compiled program (benchmarks/bench_release.py).  Checked here against
the pulsar's own layout — the model as ``Pulsar.design_matrix`` and ``Pulsar.residuals``
evaluate it — on NANOGrav 9-year J1903+0327 (DD, 1802 TOAs, 36 DMX, FD1–2, a JUMP), and the host solver
against the JAX factor, with and without zero-weight padded rows.
"""

import logging
import warnings

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import DATA
from jaxtiming.fit import wls_fit

NG9 = DATA / "NANOGrav_9yv1"


@pytest.fixture(scope="module")
def psr():
    from jaxtiming.release import find_pairs, load_release_pulsar

    (files,) = [f for f in find_pairs(NG9, noise_dir=NG9) if f.stem.startswith("J1903+0327")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = load_release_pulsar(files, ephem="DE421", clock_dir=DATA / "clock")
    assert p.spec.binary == "DD" and p.spec.dmx and p.spec.fd and p.spec.jumps
    return p


def _packed(psr, fit=None):
    from jaxtiming.model.layout import pack
    from jaxtiming.pulsar import FITTABLE, is_fittable

    return pack(psr.params, psr.data, psr.spec, tuple(psr.fit_names if fit is None else fit), len(psr.toas),
                fittable=is_fittable, order=FITTABLE)


def test_layout_pads_and_renames(psr):
    from jaxtiming.model.layout import toa_bucket

    p, d, spec, cols, index, rename = _packed(psr)
    n = len(psr.toas)
    assert d["dt_hi"].shape == (toa_bucket(n),) and toa_bucket(n) >= n
    assert np.array_equal(d["dt_hi"][:n], np.asarray(psr.data["dt_hi"]))
    assert spec.dmx == ("DMX[]",) and spec.jumps == ("JUMP[]",) and spec.fd == ("FD[]",)
    ndmx = len(psr.spec.dmx)
    assert len(p["DMX[]"]) % 256 == 0 and np.array_equal(p["DMX[]"][:ndmx], [psr.params[k] for k in psr.spec.dmx])
    assert np.all(p["DMX[]"][ndmx:] == 0) and "dmx_masks" not in d
    # each TOA's DMX index is the one mask row that selects it (past the end where none does)
    masks = np.asarray(psr.data["dmx_masks"])
    want = np.where(masks.any(axis=0), np.argmax(masks, axis=0), len(p["DMX[]"]))
    assert np.array_equal(d["dmx_index"][:n], want) and d["dmx_index"].shape == (toa_bucket(n),)
    assert np.all(masks[want[masks.any(axis=0)], np.flatnonzero(masks.any(axis=0))] == 1)
    for k in psr.spec.fd:                                         # FDk is entry k − 1
        assert p["FD[]"][int(k[2:]) - 1] == psr.params[k]
    flat = []
    for k in cols:
        flat += [f"{k}{i}" for i in range(len(p[k]))] if k.endswith("[]") else [k]
    assert [flat[i] for i in index] == [f"{rename[k][0]}{rename[k][1]}" if k in rename else k
                                       for k in psr.fit_names]
    assert float(d["f0_scale"]) == psr.spec.f0_scale and spec.f0_scale == 1.0


def test_layout_residuals_and_design_equal_the_own_layout(psr):
    """Renaming and zero padding only: the first N rows, requested columns, are the pulsar's own
    (tolerance 1e-12 relative per column: the same operations; XLA may fuse them differently,
    which moves the last bits of the spin phase, ≲ 1e-9 cycles = 5e-12 s at 465 Hz)."""
    from jaxtiming.model.design import residuals_and_design_jit

    n = len(psr.toas)
    p, d, spec, cols, index, _ = _packed(psr)
    r, M = residuals_and_design_jit(p, d, spec=spec, fit=cols)
    r, M = np.asarray(r)[:n], np.asarray(M)[:n][:, index]
    M0 = psr.design_matrix()
    r0 = psr.residuals()
    assert M.shape == M0.shape
    assert np.max(np.abs(M - M0) / np.max(np.abs(M0), axis=0)) < 1e-12
    assert np.max(np.abs(r - r0)) < 1e-10      # s: spin-phase rounding (see docstring) × 20


def test_chunks_equal_one_run_on_all_rows(psr):
    """The layout's program run on blocks of :data:`~jaxtiming.model.layout.TOA_CHUNK` TOAs
    (:func:`~jaxtiming.model.layout.in_chunks`, what the fit and ``design_matrix(shared=True)``
    do) against one run on all the padded rows, for a DD and an ELL1 pulsar of two chunks, a
    pulsar without a binary, and the DD one of one chunk: the residuals bit for bit, the design
    matrix to 1e-14 of each column's largest entry (the same row-wise operations; XLA fuses a
    program of another shape differently, which moves the last bits: ≤ 7e-16 measured on the
    9-year release)."""
    from jaxtiming.model.design import residuals_and_design_jit
    from jaxtiming.model.layout import TOA_CHUNK, chunks, in_chunks
    from jaxtiming.release import find_pairs, load_release_pulsar

    others = []
    for f in find_pairs(NG9, noise_dir=NG9):
        if f.stem.startswith(("B1855+09", "J2317+1439", "J1923+2515")):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                others.append(load_release_pulsar(f, ephem="DE421", clock_dir=DATA / "clock"))
    seen = set()
    for q in [psr, *others]:
        n = len(q.toas)
        p, d, spec, cols, _, _ = _packed(q)
        assert len(chunks(d)) == -(-n // TOA_CHUNK)
        r1, M1 = (np.asarray(x)[:n] for x in residuals_and_design_jit(p, d, spec=spec, fit=cols))
        r, M = in_chunks(residuals_and_design_jit, p, d, n, spec=spec, fit=cols)
        assert np.array_equal(r, r1), q.name
        assert np.max(np.abs(M - M1) / np.maximum(np.max(np.abs(M1), axis=0), 1e-300)) < 1e-14, q.name
        seen.add((q.spec.binary, len(chunks(d))))
    assert {("DD", 1), ("DD", 2), ("ELL1", 2), (None, 1)} <= seen, seen


def test_fit_equals_the_factor_of_the_own_layout(psr):
    """Pulsar.fit (shared layout, host SVD) against wls_factor/wls_apply on the pulsar's own
    design matrix and residuals: offsets within 1e-6 formal errors (the residuals may differ by
    ≲ 1e-10 s, i.e. ~1e-4 of a 1 µs TOA error, spread over N TOAs), errors to 1e-9."""
    from jaxtiming.fit import formal_errors, wls_apply, wls_factor

    res = wls_fit(psr)
    fac = wls_factor(jnp.asarray(psr.design_matrix()), psr.sigma_s)
    dp, post, chi2 = wls_apply(fac, jnp.asarray(psr.residuals()))
    err = np.asarray(formal_errors(fac))
    assert np.max(np.abs(res.offsets - np.asarray(dp)) / err) < 1e-6
    assert np.allclose(res.formal_error, err, rtol=1e-9)
    assert np.isclose(res.chi2_linearised, float(chi2), rtol=1e-6)   # the factor's χ² is the linearised one
    # the post-fit model re-evaluated at the fitted values: the own layout's residuals there
    again = psr.residuals({**psr.params, **res.values})
    assert np.max(np.abs(res.refit_residuals_s - again)) < 1e-10


def test_zero_weight_padding_does_not_change_a_fit():
    """Rows with σ = ∞ (weight 0) added to a problem leave Δp, the covariance and χ² as they
    were, in the JAX factor and the host solver alike (tolerance: float64 rounding of a
    well-conditioned 5-column problem, 1e-10 of a formal error)."""
    from jaxtiming.fit import wls_apply, wls_factor, wls_factor_svd, wls_solve_host

    rng = np.random.default_rng(1)
    n, k = 300, 5
    t = np.linspace(-1, 1, n)
    M = np.stack([np.ones(n), t, t**2, np.sin(5 * t), 1e3 * np.cos(2 * t)], axis=1)
    sigma = rng.uniform(0.5, 2.0, n) * 1e-6
    r = rng.normal(size=n) * sigma
    Mp = np.vstack([M, rng.normal(size=(37, k))])
    sp = np.concatenate([sigma, np.full(37, np.inf)])
    rp = np.concatenate([r, rng.normal(size=37)])
    fac = wls_factor(jnp.asarray(M), jnp.asarray(sigma))
    dp, _, chi2 = wls_apply(fac, jnp.asarray(r))
    facp, *_ = wls_factor_svd(jnp.asarray(Mp), jnp.asarray(sp))
    dpp, _, chi2p = wls_apply(facp, jnp.asarray(rp))
    err = np.sqrt(np.diag(np.asarray(fac.cov)))
    assert np.max(np.abs(np.asarray(dpp) - np.asarray(dp)) / err) < 1e-10
    assert np.allclose(np.asarray(facp.cov), np.asarray(fac.cov), rtol=1e-10)
    assert np.isclose(float(chi2p), float(chi2), rtol=1e-10)
    host = wls_solve_host(Mp, sp, rp)
    assert np.max(np.abs(host["dp"] - np.asarray(dp)) / err) < 1e-10
    assert np.allclose(host["err"], err, rtol=1e-10)
    assert np.isclose(host["chi2"], float(chi2), rtol=1e-10)


def test_pulsars_of_one_layout_share_one_program(psr):
    """An extra JUMP changes the pulsar's own layout (a new spec: a new program for
    ``Pulsar.design_matrix``) but not the shared one: the second fit compiles nothing."""
    from jaxtiming.model.design import residuals_and_design_jit

    other = psr.with_jumps({"half": psr.tim.mjd < np.median(psr.tim.mjd)})
    assert other.spec != psr.spec
    wls_fit(psr)
    before = residuals_and_design_jit._cache_size()
    wls_fit(other)
    assert residuals_and_design_jit._cache_size() == before


def test_shared_design_matrix_equals_own(shared_data):
    """``Pulsar.design_matrix(shared=True)`` (the fit's shared layout, used by ``impact``) equals the
    pulsar's own to 1e-12 of each column's scale (padding adds exact zeros; the compiled programs
    differ, so agreement is to round-off)."""
    import warnings

    from jaxtiming.pulsar import load_pulsar

    d = shared_data / "NANOGrav_9yv1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(d / "J1923+2515_NANOGrav_9yv1.gls.par", d / "J1923+2515_NANOGrav_9yv1.tim", ephem="DE421")
    a, b = psr.design_matrix(), psr.design_matrix(shared=True)
    scale = np.abs(a).max(axis=0)
    assert np.all(np.abs(a - b) <= 1e-12 * scale)


def test_overlapping_dmx_ranges_keep_the_own_layout(psr):
    """A TOA in two DMX ranges gets both (PINT's sum), which one index per TOA cannot say: the
    shared layout declines and the fit falls back to the pulsar's own masks."""
    masks = np.array(psr.data["dmx_masks"])
    j = int(np.flatnonzero(masks[0])[0])
    masks[1, j] = 1.0
    data = {**psr.data, "dmx_masks": masks}
    from jaxtiming.model.layout import pack
    from jaxtiming.pulsar import FITTABLE, is_fittable

    assert pack(psr.params, data, psr.spec, tuple(psr.fit_names), len(psr.toas), fittable=is_fittable,
                order=FITTABLE) is None
    assert _packed(psr) is not None


def test_compile_fit_compiles_the_program_the_fit_runs(psr, caplog):
    """After :func:`jaxtiming.fit.compile_fit` the WLS fit compiles no program of its own (the
    release loop's worker thread compiles exactly what the fit then runs): JAX's compile log
    shows the design program compiled (or read from the persistent cache) in ``compile_fit``
    and not in the fit, which also re-evaluates the model with it."""
    from dataclasses import replace

    import jax

    from jaxtiming.fit import compile_fit
    from jaxtiming.model.design import residuals_and_design_jit
    from jaxtiming.model.timing import residuals_jit

    # the layout's columns are all its fittables, whatever the fit list; nor do weights matter
    p = psr.with_fit([k for k in psr.fit_names if k != "PX"])
    p = replace(p, toas=replace(p.toas, error_us=np.asarray(p.toas.error_us) * 2.0))
    residuals_and_design_jit.clear_cache()    # so that the programs are new (the persistent cache serves them)
    residuals_jit.clear_cache()

    def compiles(run):
        caplog.clear()
        with caplog.at_level(logging.WARNING), jax.log_compiles(True):
            run()
        # an XLA compilation, or its program read from the persistent cache (not the lowering)
        msgs = [r.getMessage() for r in caplog.records]
        return {name for name in ("residuals_and_design_jit", "residuals") for m in msgs
                if f"Finished XLA compilation of jit({name})" in m or f"cache hit for 'jit_{name}'" in m}

    assert compiles(lambda: compile_fit(p)) == {"residuals_and_design_jit"}
    assert compiles(lambda: wls_fit(p, iterations=2)) == set()
