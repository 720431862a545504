"""The Monte-Carlo engine: fast path = direct path, determinism, white-noise calibration,
results file, checkpoint and resume after SIGKILL."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import jaxtiming  # noqa: F401
from conftest import std_and_se


@pytest.fixture(scope="module")
def j1713():
    from jaxtiming.simulate.builtin import builtin_pulsar

    return builtin_pulsar("J1713+0747")


def _run(psr, **kw):
    from jaxtiming.montecarlo import SweepConfig, sweep

    opts = {k: kw.pop(k) for k in ("chunk", "workers", "store") if k in kw}
    return sweep(psr, SweepConfig(**kw), **opts)


def test_fast_path_equals_direct_path(j1713):
    """Same random inputs, explicit residuals at every TOA and an explicit fit against the
    Jacobi–Anger/Chebyshev fast path: ≤ 1e-10 of each parameter's spread.  The bound: the
    expansion drops terms below 1e-14 of the largest and the basis is orthogonalised to 1e-15,
    so the two paths differ by rounding summed over ~100 terms and 1000 sources (measured ~1e-12)."""
    kw = dict(amplitudes=(3e-15, 3e-14), realisations=100, seed=3)
    fast = _run(j1713, path="fast", **kw)
    direct = _run(j1713, path="direct", **kw)
    spread = direct["offset"].std(axis=1, keepdims=True)
    dev = np.max(np.abs(fast["offset"] - direct["offset"]) / spread)
    print(f"\nmax |fast − direct| / std = {dev:.1e}")
    assert dev < 1e-10
    assert np.allclose(fast["chi2"], direct["chi2"], rtol=1e-9)
    nowhite = dict(kw, white=False)
    f0, d0 = _run(j1713, path="fast", **nowhite), _run(j1713, path="direct", **nowhite)
    assert np.max(np.abs(f0["offset"] - d0["offset"]) / d0["offset"].std(axis=1, keepdims=True)) < 1e-10


def test_results_do_not_depend_on_chunk_size(j1713):
    kw = dict(amplitudes=(1e-14, 5e-14), realisations=150, seed=11)
    ref = _run(j1713, **kw)
    # worker processes: test_pool_process_tasks_equal_this_process_and_the_pool_is_kept
    for opts in ({"chunk": 50}, {"chunk": 100}):
        other = _run(j1713, **kw, **opts)
        for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"):
            scale = np.max(np.abs(ref[k]))
            assert np.max(np.abs(other[k] - ref[k])) <= 1e-12 * scale, (opts, k)


def test_pool_process_tasks_equal_this_process_and_the_pool_is_kept(j1713):
    """A sweep's tasks run in this process and in the kept pool's processes
    (``_sweep._run_shared``), whichever is free; which ones ran where depends on timing.  So the
    pool's side is checked directly: a job of every task, run in a pool process
    (``_worker_tasks``, the kernel sent as arrays), equals this process's sweep to 1e-12 of each
    quantity's largest value (the same program on the same inputs: rounding only).  The pool is
    kept for the next sweep (whose results equal the reference) and dropped after a sweep that
    failed (its processes may be mid-task; the next sweep starts a new one)."""
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.montecarlo import _sweep as S

    cfg = SweepConfig(amplitudes=(1e-14, 5e-14), realisations=150, seed=11, sources=200)
    ref = sweep(j1713, cfg)
    rc = cfg.resolved()
    kern = S.build_kernel(j1713.design_matrix(), j1713.toas.error_us * 1e-6,
                          np.asarray(j1713.data["dt_hi"] + j1713.data["dt_lo"]), rc.band,
                          dist_m=S._pulsar_distance_m(j1713, rc))
    runner = S._TaskRunner(kern, rc, 50)
    tasks = [(ia, r0, r0 + 50) for ia in range(2) for r0 in (0, 50, 100)]
    pool = S._POOL.get(1)
    parts = dict(pool.apply(S._worker_tasks, (S._job_head(runner, kern, rc, 50) + (tasks,),)))
    assert sorted(parts) == tasks
    names = ("offset", "formal_error_scaled", "chi2", "wrms_us")
    for k in names:
        got = np.stack([np.concatenate([parts[(ia, r0, r0 + 50)][k] for r0 in (0, 50, 100)]) for ia in range(2)])
        assert np.max(np.abs(got - ref[k])) <= 1e-12 * np.max(np.abs(ref[k])), k

    both = sweep(j1713, cfg, workers=2, chunk=50)
    assert S._POOL.pool is pool, "the pool is kept between sweeps"
    assert both["timing"]["workers"] == 2 and "tasks_in_pool" in both["timing"]
    for k in names:
        assert np.max(np.abs(both[k] - ref[k])) <= 1e-12 * np.max(np.abs(ref[k])), k

    def fail(done, total):
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        sweep(j1713, cfg, workers=2, chunk=50, progress=fail)
    assert S._POOL.pool is None, "a failed sweep's pool is not reused"


@pytest.mark.slow
def test_shared_programs_give_the_same_results(j1713):
    """share_programs pads the kernel with zeros (parameters to a multiple of 8, Chebyshev terms
    and rank to the largest expansion of the same TOAs): a narrow-band sweep after a normal-band
    one, and a fit without XDOT after one with it, equal the unpadded sweeps to rounding (1e-12
    of each quantity's largest value: the padded products add exact zeros, only the summation
    order may change), on the fast path, the direct path and across worker processes."""
    from jaxtiming.montecarlo._sweep import SweepConfig, _shared_program_kernel, build_kernel, sweep
    from jaxtiming.paper.compute import with_extra_fit

    yr = 1.0 / (365.25 * 86400.0)
    psrx = with_extra_fit(j1713, ("XDOT",))
    sweep(psrx, SweepConfig(amplitudes=(1e-14,), realisations=50, sources=40), share_programs=True)
    for path, workers in (("fast", 1), ("direct", 1), ("fast", 2)):
        cfg = SweepConfig(amplitudes=(1e-14, 4e-14), realisations=100, sources=60, seed=5, path=path,
                          band=(0.9 * yr, 1.1 * yr))
        ref = sweep(j1713, cfg, workers=workers)
        got = sweep(j1713, cfg, workers=workers, share_programs=True)
        assert got["offset"].shape == ref["offset"].shape
        for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"):
            scale = np.max(np.abs(ref[k]))
            assert np.max(np.abs(got[k] - ref[k])) <= 1e-12 * scale, (path, workers, k)
    # the narrow band's kernel was grown to the normal band's expansion and to 24 parameters
    t = np.asarray(j1713.data["dt_hi"] + j1713.data["dt_lo"])
    narrow = build_kernel(j1713.design_matrix(), j1713.sigma_s, t, (0.9 * yr, 1.1 * yr), dist_m=1e19)
    normal = build_kernel(psrx.design_matrix(), psrx.sigma_s, t, (1e-9, 1e-7), dist_m=1e19)
    shared = _shared_program_kernel(narrow)
    assert narrow.n_cheb < normal.n_cheb == shared.n_cheb
    assert shared.M.shape[1] == 8 * -(-len(j1713.fit_names) // 8) and float(shared.dof) == float(narrow.dof)


def test_white_noise_alone_gives_error_ratio_one(j1713):
    """At a negligible GWB amplitude the spread of every fitted parameter equals its formal error:
    with R = 2000 realisations the relative error of a standard deviation is 1/sqrt(2R) = 1.6%;
    allow 4σ (6.3%) for the ~25 parameters compared.  The mean reduced χ² is 1 within
    4·sqrt(2/dof)/sqrt(R)."""
    out = _run(j1713, amplitudes=(1e-19,), realisations=2000, seed=5)
    ratio = out["offset"][0].std(axis=0) / out["formal_error"][0, 0]
    assert np.all(np.abs(ratio - 1) < 4 / np.sqrt(2 * 2000)), ratio
    dof = len(j1713.toas) - len(j1713.fit_names)
    chi2r = out["chi2"][0] / dof
    assert abs(chi2r.mean() - 1) < 4 * np.sqrt(2 / dof) / np.sqrt(2000)
    assert np.all(np.abs(out["offset"][0].mean(axis=0) / out["formal_error"][0, 0]) < 4 / np.sqrt(2000))


def test_error_ratio_grows_with_amplitude_and_is_linear_without_white_noise(j1713):
    """Without white noise the GWB offsets scale exactly with A for common random numbers: the
    explicit residuals at every TOA and their explicit fit (the direct path), so that the
    linearity the shared-amplitude fast path relies on is checked independently of it."""
    out = _run(j1713, amplitudes=(1e-14, 4e-14), realisations=50, white=False, common_random=True, seed=2,
               path="direct")
    assert np.allclose(out["offset"][1], 4.0 * out["offset"][0], rtol=1e-9, atol=0)


def test_common_random_sweep_equals_the_direct_path_at_every_amplitude(j1713):
    """With common random numbers the fast path accumulates a realisation range's sources once,
    at unit amplitude, and finishes every amplitude from it.  Against the direct path (explicit
    residuals and fit at each amplitude, white noise on): the bounds of
    test_fast_path_equals_direct_path, for both generators; one source pass per realisation
    range (``timing.source_passes``), and the results do not depend on the range's length
    (rounding: 1e-12 of the largest value)."""
    kw = dict(amplitudes=(3e-15, 1e-14, 3e-14, 1e-13), realisations=100, seed=4, common_random=True)
    runs = {}
    for gen in ("planewave", "fourier"):
        fast = runs[gen] = _run(j1713, generator=gen, **kw)
        direct = _run(j1713, generator=gen, path="direct", **kw)
        assert fast["timing"]["source_passes"] == 1 and fast["timing"]["tasks"] == 4
        spread = direct["offset"].std(axis=1, keepdims=True)
        assert np.max(np.abs(fast["offset"] - direct["offset"]) / spread) < 1e-10, gen
        for k in ("chi2", "formal_error_scaled", "wrms_us"):
            assert np.allclose(fast[k], direct[k], rtol=1e-9, atol=0), (gen, k)
    halves = _run(j1713, chunk=50, **kw)
    assert halves["timing"]["source_passes"] == 2
    for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"):
        ref = runs["planewave"][k]
        assert np.max(np.abs(halves[k] - ref)) <= 1e-12 * np.max(np.abs(ref)), k


def test_common_random_sweep_resumes_from_its_parts(j1713, tmp_path):
    """A shared-amplitude sweep saves one part per (amplitude, realisation range), as any sweep:
    with some parts removed, a rerun loads the rest, recomputes the ranges that lost a part
    (one accumulation each) and gives the same results."""
    from jaxtiming.montecarlo import PartStore

    kw = dict(amplitudes=(3e-15, 1e-14, 3e-14), realisations=100, seed=7, common_random=True, chunk=50)
    full = _run(j1713, store=PartStore(tmp_path / "parts", "crn"), **kw)
    parts = sorted((tmp_path / "parts").glob("a*_r*.npz"))
    assert len(parts) == 6
    for f in parts[:2]:                 # the first amplitude's two ranges
        f.unlink()
    store = PartStore(tmp_path / "parts", "crn")
    again = _run(j1713, store=store, **kw)
    assert store.loaded == 4
    assert again["timing"]["source_passes"] == 2
    for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"):
        assert np.array_equal(full[k], again[k]), k


def test_common_random_numbers_draw_the_independent_sweeps_distribution(j1713):
    """Common random numbers change which numbers each amplitude draws, not their distribution:
    at each amplitude the spreads of PX, PMRA, F0 and F1 (white noise on) and the mean post-fit
    χ² agree with an independent-amplitude sweep's (another seed) within 4 combined standard
    errors (kurtosis-aware for the spreads; χ²'s from its sample variance), 2000 realisations."""
    kw = dict(amplitudes=(1e-14, 5e-14), realisations=2000)
    crn = _run(j1713, common_random=True, seed=5, **kw)
    ind = _run(j1713, seed=6, **kw)
    names = list(j1713.fit_names)
    cols = [names.index(k) for k in ("PX", "PMRA", "F0", "F1")]
    for ia in range(2):
        s1, e1 = std_and_se(crn["offset"][ia][:, cols])
        s2, e2 = std_and_se(ind["offset"][ia][:, cols])
        assert np.all(np.abs(s1 - s2) / np.hypot(e1, e2) < 4), (ia, s1, s2)
        c1, c2 = crn["chi2"][ia], ind["chi2"][ia]
        se = np.hypot(c1.std(), c2.std()) / np.sqrt(len(c1))
        assert abs(c1.mean() - c2.mean()) < 4 * se, ia


def _cli(args, **kw):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    return subprocess.Popen([sys.executable, "-m", "jaxtiming.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


# slow (about 50 s: three sweep processes): resuming from checkpoint parts after an interruption, and
# damaged or foreign parts, stay in the default run in tests/montecarlo/test_faults.py
@pytest.mark.slow
def test_resume_after_sigkill_equals_uninterrupted_run(tmp_path):
    xr = pytest.importorskip("xarray")
    common = ["sweep", "--pulsar", "J1713+0747", "--amplitudes", "1e-15:1e-13:8", "--realisations", "100",
              "--chunk", "50", "--workers", "1", "--seed", "7"]
    clean = tmp_path / "clean.nc"
    p = _cli(common + ["-o", str(clean)])
    assert p.wait(timeout=300) == 0, p.stderr.read().decode()
    killed = tmp_path / "killed.nc"
    parts = pathlib.Path(str(killed) + ".parts")
    p = _cli(common + ["-o", str(killed)])
    t0 = time.time()
    def finished_parts():          # a part being written when the kill lands is NAME.tmp.npz, never reused
        return [q for q in parts.glob("a*.npz") if ".tmp" not in q.name]

    while time.time() - t0 < 240 and p.poll() is None:
        if parts.exists() and len(finished_parts()) >= 4:
            break
        time.sleep(0.05)
    if p.poll() is not None:
        pytest.fail("the sweep finished before it could be killed: make the grid larger")
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    n_before = len(finished_parts())
    assert 4 <= n_before < 16 and not killed.exists()
    p = _cli(common + ["-o", str(killed)])
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()
    assert b"resumed" in out
    a, b = xr.open_dataset(clean), xr.open_dataset(killed)
    for k in ("offset", "formal_error", "formal_error_scaled", "chi2", "wrms", "phase_ok"):
        np.testing.assert_array_equal(a[k].values, b[k].values)
    assert b.attrs["resumed_tasks"] == n_before and not parts.exists()


def test_results_file_layout(tmp_path):
    xr = pytest.importorskip("xarray")
    from jaxtiming.cli import main

    out = tmp_path / "r.nc"
    assert main(["sweep", "--pulsar", "J1713+0747", "--amplitudes", "1e-14,2e-14", "--realisations", "50",
                 "--workers", "1", "-o", str(out)]) == 0
    ds = xr.open_dataset(out)
    assert ds["offset"].dims == ("amplitude", "realisation", "parameter")
    assert list(ds["amplitude"].values) == [1e-14, 2e-14]
    assert "PX" in list(ds["parameter"].values) and ds.sizes["realisation"] == 50
    for k in ("offset", "formal_error", "formal_error_scaled", "chi2", "wrms", "phase_ok"):
        assert "units" in ds[k].attrs
    for k in ("config", "seed", "versions", "inputs", "executor"):
        assert k in ds.attrs
    assert ds.attrs["executor"] == "single"


def test_bad_sweep_options_are_one_line_errors(tmp_path, capsys):
    from jaxtiming.cli import main

    assert main(["sweep", "--pulsar", "J1713+0747", "--amplitudes", "1e-14:0:3", "-o", str(tmp_path / "x.nc")]) == 2
    assert "bad amplitude grid" in capsys.readouterr().err
    assert main(["sweep", "--pulsar", "B0000+00", "-o", str(tmp_path / "x.nc")]) == 2
    assert "no built-in pulsar" in capsys.readouterr().err


def test_gaussian_generator_in_the_sweep(j1713):
    """The Gaussian generator: fast = direct (≤ 1e-10 of the spread: the fast path is the same
    linear map compressed by an SVD at 1e-15, so only rounding differs), and its spreads agree with
    the plane-wave generator's within 4 combined standard errors (kurtosis-aware) for PX, PMRA,
    F0, F1 at A = 2e-14 (2000 realisations each, white noise off)."""
    kw = dict(amplitudes=(2e-14,), realisations=2000, white=False)
    gf = _run(j1713, generator="fourier", seed=1, **kw)
    gd = _run(j1713, generator="fourier", path="direct", seed=1, **dict(kw, realisations=100))
    sd = gd["offset"].std(axis=1, keepdims=True)
    assert np.max(np.abs(gf["offset"][:, :100] - gd["offset"]) / sd) < 1e-10
    pw = _run(j1713, generator="planewave", seed=2, **kw)
    names = list(j1713.fit_names)
    cols = [names.index(k) for k in ("PX", "PMRA", "F0", "F1")]
    s1, e1 = std_and_se(gf["offset"][0][:, cols])
    s2, e2 = std_and_se(pw["offset"][0][:, cols])
    z = (s1 - s2) / np.hypot(e1, e2)
    assert np.all(np.abs(z) < 4), z


@pytest.mark.slow
def test_iterated_fit_and_phase_wrap(j1713):
    """One Gauss–Newton iteration of the full model equals the linearised fit (up to the delays'
    dependence on the shifted times, |dΔ/dt| ≲ 1e-4, so ≤ 1e-2 of the spread); more iterations
    never increase χ²; phase tracking recovers the true pulse numbers at small amplitudes
    (identical results) and loses them when the residuals reach many pulse periods."""
    kw = dict(realisations=32, seed=3, white=False)
    lin = _run(j1713, amplitudes=(1e-14,), **kw)
    it1 = _run(j1713, amplitudes=(1e-14,), fit="iterated", n_iter=1, **kw)
    sd = lin["offset"].std(axis=1, keepdims=True)
    assert np.max(np.abs(it1["offset"] - lin["offset"]) / sd) < 1e-2
    it3 = _run(j1713, amplitudes=(1e-14,), fit="iterated", n_iter=3, **kw)
    assert np.all(it3["chi2"] <= it1["chi2"] * (1 + 1e-12))
    wrap = _run(j1713, amplitudes=(1e-14, 3e-10), fit="iterated", n_iter=1, phase_wrap=True, **kw)
    assert wrap["phase_ok"][0].all() and not wrap["phase_ok"][1].any()
    np.testing.assert_array_equal(wrap["offset"][0], it1["offset"][0])
    # the largest |GWB residual| of each realisation: with the same sources at both amplitudes it
    # scales with A (h_c ∝ A), and it lies below half a period where the phase is kept, above it
    # where it is lost
    same = _run(j1713, amplitudes=(1e-14, 3e-10), fit="iterated", n_iter=1, phase_wrap=True,
                common_random=True, **kw)
    half = 0.5 / float(j1713.params["F0"])
    peak = same["peak_gwb_s"]
    assert np.all(peak[0] < half) and np.all(peak[1] > half)
    np.testing.assert_allclose(peak[1] / peak[0], 3e4, rtol=1e-9)
