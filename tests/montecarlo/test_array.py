"""Array mode: one shared GW background per realisation, every pulsar refitted; identical results
whatever the chunking, the executor (one process, 2 sharded host devices, Dask local:2, a Dask
worker killed mid-run) and Hellings–Downs correlated injected residuals.

Tolerance of the executor comparisons: IDENTICAL_RTOL = 1e-12 of each quantity's largest value
(the issue's bound).  Every executor runs the same XLA program on the same random numbers (one
stream per (spectrum, amplitude, block of 50 realisations)), in the same batches of 16
realisations, so in practice the results agree bit for bit.
"""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import jaxtiming  # noqa: F401

IDENTICAL_RTOL = 1e-12
KEYS = ("offset", "formal_error_scaled", "chi2", "wrms_us")
SMALL = dict(n=4, span_yr=(5.0, 8.0), cadence_days=(30.0,))


def _cfg(**kw):
    from jaxtiming.montecarlo import SweepConfig

    base = dict(amplitudes=(1e-15, 1e-14, 5e-14), realisations=150, sources=200, seed=5)
    return SweepConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def small():
    """4 synthetic pulsars (spin + astrometry + DM, 2 TOA counts) and their array kernel."""
    from jaxtiming.montecarlo._array import build_array_kernel
    from jaxtiming.simulate.synthetic import synthetic_array

    ps = synthetic_array(**SMALL)
    return ps, build_array_kernel(ps, _cfg())


@pytest.fixture(scope="module")
def reference(small):
    from jaxtiming.montecarlo import sweep_array

    ps, kk = small
    return sweep_array(ps, _cfg(), kernel=kk, devices=1)


def _assert_identical(a, b, what):
    for k in KEYS:
        scale = np.nanmax(np.abs(a[k]))
        dev = np.nanmax(np.abs(a[k] - b[k]))
        assert np.array_equal(np.isnan(a[k]), np.isnan(b[k])), (what, k)
        assert dev <= IDENTICAL_RTOL * scale, (what, k, dev / scale)


def test_synthetic_array():
    from jaxtiming.simulate.synthetic import isotropic_directions, synthetic_array

    ps = synthetic_array(3, span_yr=(5.0, 10.0), cadence_days=30.0, error_us=0.3)
    assert len({p.name for p in ps}) == 3
    for p, span in zip(ps, (5.0, 10.0, 5.0)):
        assert p.fit_names == ("Offset", "RAJ", "DECJ", "PMRA", "PMDEC", "PX", "F0", "F1", "DM", "DM1")
        assert len(p.toas) == 2 * (round(span * 365.25 / 30.0) + 1)
        assert set(np.round(p.toas.freq_mhz)) == {1400.0, 820.0}
        assert np.allclose(p.toas.error_us, 0.3)
    # isotropic: <n> -> 0 and <n n^T> -> I/3 within 4 sigma of 2000 points
    ra, dec = isotropic_directions(2000)
    n = np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], 1)
    assert np.all(np.abs(n.mean(0)) < 4 * np.sqrt(1 / 3 / 2000))
    with pytest.raises(ValueError, match="span_yr"):
        synthetic_array(2, span_yr=-1.0)


def test_synthetic_consistent_toas():
    """``consistent=True`` moves the TOAs onto the model: noise-free residuals < 1 ns."""
    from jaxtiming.simulate.synthetic import synthetic_array

    [p] = synthetic_array(1, span_yr=3.0, cadence_days=60.0, consistent=True)
    assert np.max(np.abs(p.residuals())) < 1e-9


def test_layout_and_white_noise(small, reference):
    out, (ps, _) = reference, small
    P, A, R = len(ps), 3, 150
    assert out["offset"].shape == (P, A, R, 10) and out["chi2"].shape == (P, A, R)
    assert out["formal_error"].shape == (P, 10) and out["pulsars"] == tuple(p.name for p in ps)
    assert out["executor"] == "single" and out["timing"]["tasks"] == A
    # at A = 1e-15 the astrometric and DM errors are white-noise dominated: ratio ~1 (150
    # realisations: a std has 1/sqrt(2R) = 5.8% error; 5 sigma over the 4 x 7 values)
    ratio = np.std(out["offset"][:, 0], axis=1) / out["formal_error"]
    astro = [1, 2, 3, 4, 5, 8, 9]
    assert np.all(np.abs(ratio[:, astro] - 1) < 5 / np.sqrt(2 * R)), ratio
    # the spin parameters absorb the red background: growing ratio with amplitude
    assert np.all(np.std(out["offset"][:, 2, :, 6], 1) > 3 * np.std(out["offset"][:, 0, :, 6], 1))


def test_results_do_not_depend_on_chunking(small, reference):
    from jaxtiming.montecarlo import sweep_array

    ps, kk = small
    for opts in ({"chunk": 50}, {"chunk": 100, "amp_chunk": 2}):
        _assert_identical(reference, sweep_array(ps, _cfg(), kernel=kk, devices=1, **opts), opts)


@pytest.mark.parametrize("pulsar_term", [False, True])
def test_fast_path_equals_direct_path(pulsar_term):
    """The array fast path (shared Chebyshev expansion, per-pulsar basis) against the direct
    path (every source at every TOA) on unequal spans and cadences from a common origin.
    Tolerances, relative to each parameter's spread at each amplitude: 1e-11 without the
    pulsar term (the expansion drops coefficients below 1e-12, summed over ~100 terms); 1e-10
    with it, where the half-lag phase ω D (1 + cos μ)/2c reaches ~1.6e5 rad and one ulp of it
    is 2.9e-11 rad — round-off that either program's fusion may round either way."""
    from dataclasses import replace

    from jaxtiming.montecarlo._array import build_array_kernel, sweep_array
    from jaxtiming.simulate.synthetic import synthetic_array

    ps = synthetic_array(4, span_yr=(5.0, 10.0), cadence_days=(14.0, 30.0))
    cfg = _cfg(pulsar_term=pulsar_term)
    kk = build_array_kernel(ps, cfg)
    fast = sweep_array(ps, cfg, kernel=kk, devices=1)
    direct = sweep_array(ps, replace(cfg, path="direct"), kernel=kk, devices=1)
    assert fast["timing"]["path"] == "fast" and direct["timing"]["path"] == "direct"
    tol = 1e-10 if pulsar_term else 1e-11
    for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"):
        spread = np.std(direct[k], axis=2, keepdims=True)
        rel = np.abs(fast[k] - direct[k]) / spread
        assert np.nanmax(rel) < tol, (k, np.nanmax(rel))
    # and the comparison can fail: a 1e-9 change of one amplitude's sources shows
    moved = sweep_array(ps, replace(cfg, amplitudes=(1e-15, 1e-14 * (1 + 1e-9), 5e-14)), kernel=kk, devices=1)
    assert np.nanmax(np.abs(moved["offset"][:, 1] - fast["offset"][:, 1])
                     / np.std(fast["offset"][:, 1], axis=1, keepdims=True)) > tol


def test_common_random_fast_path_equals_direct_path_at_every_amplitude(small):
    """With common random numbers a task's amplitudes share one accumulation at unit amplitude
    (``timing.source_passes``: one a realisation range), finished on the host for each; against
    the direct path (every source at every TOA, each amplitude run on its own), white noise and
    the pulsar term on: the 1e-10 bound of test_fast_path_equals_direct_path."""
    from dataclasses import replace

    from jaxtiming.montecarlo import sweep_array

    ps, kk = small
    cfg = _cfg(common_random=True)
    fast = sweep_array(ps, cfg, kernel=kk, devices=1)
    direct = sweep_array(ps, replace(cfg, path="direct"), kernel=kk, devices=1)
    assert fast["timing"]["source_passes"] == 1 and fast["timing"]["amp_chunk"] == 3
    assert direct["timing"]["source_passes"] == 3
    for k in KEYS:
        spread = np.std(direct[k], axis=2, keepdims=True)
        assert np.nanmax(np.abs(fast[k] - direct[k]) / spread) < 1e-10, k


def test_padding_of_unequal_parameter_sets():
    """A pulsar fitting fewer parameters gets NaN in the padded columns.  The shared sources
    are drawn before the per-pulsar white-noise numbers, so the GWB part (white noise off) of a
    pulsar does not depend on which other pulsars share the background."""
    from jaxtiming.montecarlo import sweep_array
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.simulate.synthetic import synthetic_array

    a, b = synthetic_array(2, span_yr=5.0, cadence_days=30.0)
    b = load_pulsar(b.par, b.tim, fit=("F0", "F1", "DM"))
    cfg = _cfg(amplitudes=(1e-14,), realisations=50, white=False)
    out = sweep_array([a, b], cfg, devices=1)
    assert np.all(np.isnan(out["offset"][1, ..., 4:])) and not np.any(np.isnan(out["offset"][1, ..., :4]))
    assert np.all(np.isnan(out["formal_error"][1, 4:]))
    assert out["parameters"][1] == ("Offset", "F0", "F1", "DM")
    alone = sweep_array([a], cfg, devices=1)
    # not bit-identical: XLA simplifies the one-pulsar loop (another fusion, another rounding
    # order), and the fit's cancellations amplify round-off; 1e-9 of each parameter's spread
    # is still ~1e6 times below any statistical effect
    spread = out["offset"][0].std(axis=1, keepdims=True)
    assert np.max(np.abs(alone["offset"][0] - out["offset"][0]) / spread) < 1e-9


SHARDED_SCRIPT = textwrap.dedent("""
    import sys, numpy as np, jax
    import jaxtiming
    from jaxtiming.montecarlo import sweep_array
    from jaxtiming.montecarlo import SweepConfig
    from jaxtiming.simulate.synthetic import synthetic_array
    assert len(jax.local_devices()) == 2, jax.local_devices()
    KEYS = ("offset", "formal_error_scaled", "chi2", "wrms_us")
    cfg = SweepConfig(amplitudes=(1e-15, 1e-14, 5e-14), realisations=150, sources=200, seed=5)
    out = sweep_array(synthetic_array(n=4, span_yr=(5.0, 8.0), cadence_days=(30.0,)), cfg, chunk=100)
    np.savez(sys.argv[1], executor=out["executor"], **{k: out[k] for k in KEYS})
""")


def test_sharded_over_two_host_devices_equals_single(tmp_path, reference):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    res = tmp_path / "sharded.npz"
    p = subprocess.run([sys.executable, "-c", SHARDED_SCRIPT, str(res)], env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    z = np.load(res)
    assert str(z["executor"]) == "sharded:2"
    _assert_identical(reference, {k: z[k] for k in KEYS}, "sharded:2")


def test_dask_local2_equals_single(small, reference):
    pytest.importorskip("distributed")
    from jaxtiming.montecarlo import sweep_array

    ps, kk = small
    out = sweep_array(ps, _cfg(), kernel=kk, dask="local:2", chunk=50)
    assert out["executor"] == "dask local:2" and out["timing"]["tasks"] == 9
    _assert_identical(reference, out, "dask local:2")


def test_dask_worker_killed_mid_run_equals_clean_run(small, reference):
    """SIGKILL a worker while it holds a task: the scheduler reschedules the lost task (the nanny
    restarts the worker) and the run completes with the clean run's results."""
    distributed = pytest.importorskip("distributed")
    from jaxtiming.montecarlo import sweep_array

    ps, kk = small
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        pids = client.run(os.getpid)
        killed = []

        def progress(done, total):
            if killed:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])

        out = sweep_array(ps, _cfg(), kernel=kk, dask=client, chunk=50, progress=progress)
        assert killed, "no worker was busy when the first task finished"
        assert out["executor"].startswith("dask tcp://127.0.0.1")
    finally:
        client.close()
        cluster.close()
    _assert_identical(reference, out, "dask, worker killed")


def test_injected_residuals_follow_hellings_downs():
    """Normalised cross-correlations of the injected residuals, averaged over 1000 realisations
    and the pairs of 24 pulsars observed at the same times, in 6 bins of angular separation,
    equal the bin averages of Hellings–Downs (Γ = hd(ζ) with the pulsar term, whose autocorrelation
    doubles the earth term's; 2 hd(ζ) without it).

    Monte-Carlo error: each pair's correlation is a ratio estimator ρ = X̄/sqrt(ĀB̄) over the
    realisations; its per-realisation influence ψ_r (delta method) is averaged over the pairs of
    a bin in each realisation — keeping the correlation between pairs sharing a pulsar — and
    se = std_r(ψ̄)/sqrt(R).  Each bin must agree within 4 se (6 bins: false-alarm ~4e-4); the
    test has power: se < 0.01 against |HD| > 0.04 in every bin.
    """
    from jaxtiming.gwb.orf import hd
    from jaxtiming.montecarlo._array import build_array_kernel, injected_residuals
    from jaxtiming.simulate.synthetic import synthetic_array

    ps = synthetic_array(24, span_yr=5.0, cadence_days=30.0, jitter=0.0)
    for pulsar_term in (True, False):
        cfg = _cfg(amplitudes=(1e-14,), realisations=1000, seed=3, pulsar_term=pulsar_term)
        kern, _ = build_array_kernel(ps, cfg)
        assert np.all(np.asarray(kern.tau) == np.asarray(kern.tau)[0])       # common times
        r = injected_residuals(kern, cfg)                                     # (R, P, N)
        d = np.asarray(kern.dirs)
        a, b = np.triu_indices(len(ps), 1)
        cz = np.sum(d[a] * d[b], 1)
        x = np.einsum("rpn,rqn->rpq", r, r)
        auto = np.einsum("rpp->rp", x)
        xm, am = x.mean(0), auto.mean(0)
        D = np.sqrt(am[a] * am[b])
        rho = xm[a, b] / D
        psi = (x[:, a, b] - rho * (auto[:, a] * np.sqrt(am[b] / am[a]) + auto[:, b] * np.sqrt(am[a] / am[b])) / 2) / D
        expect = np.asarray(hd(cz)) * (1.0 if pulsar_term else 2.0)
        edges = np.cos(np.radians([0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.01]))
        for i in range(6):
            m = (cz <= edges[i]) & (cz > edges[i + 1])
            se = psi[:, m].mean(1).std() / np.sqrt(cfg.realisations)
            got, want = rho[m].mean(), expect[m].mean()
            assert se < 0.01 and abs(want) > 0.04, (i, se, want)
            assert abs(got - want) < 4 * se, (pulsar_term, i, got, want, se)


def _write_pair(tmp_path, psr):
    from jaxtiming.io.par import write_par
    from jaxtiming.io.tim import write_tim

    par = tmp_path / f"{psr.name}.par"
    tim = tmp_path / f"{psr.name}.tim"
    write_par(psr.par, par)
    write_tim(psr.tim, tim)
    return par, tim


def test_cli_array_mode(tmp_path):
    xr = pytest.importorskip("xarray")
    from jaxtiming.cli import main
    from jaxtiming.simulate.synthetic import synthetic_array

    pairs = [_write_pair(tmp_path, p) for p in synthetic_array(2, span_yr=5.0, cadence_days=60.0)]
    common = ["sweep", "--amplitudes", "1e-15,1e-14", "--realisations", "50", "--sources", "100", "--seed", "2"]
    o1, o2 = tmp_path / "pairs.nc", tmp_path / "toml.nc"
    args = [x for par, tim in pairs for x in ("--par", str(par), "--tim", str(tim))]
    assert main(common + args + ["-o", str(o1)]) == 0
    toml = tmp_path / "array.toml"
    toml.write_text("".join(f'[[pulsar]]\npar = "{par.name}"\ntim = "{tim.name}"\n' for par, tim in pairs))
    assert main(common + ["--array", str(toml), "-o", str(o2)]) == 0
    # a directory of NAME.par + NAME.tim pairs: the pulsars in name order
    folder = tmp_path / "array"
    folder.mkdir()
    for par, tim in sorted(pairs):
        (folder / par.name).write_text(par.read_text())
        (folder / tim.name).write_text(tim.read_text())
    o3, o4 = tmp_path / "dir.nc", tmp_path / "sorted.nc"
    assert main(common + ["--array", str(folder), "-o", str(o3)]) == 0
    args = [x for par, tim in sorted(pairs) for x in ("--par", str(par), "--tim", str(tim))]
    assert main(common + args + ["-o", str(o4)]) == 0
    a, b, c, d = (xr.open_dataset(o) for o in (o1, o2, o3, o4))
    assert a["offset"].dims == ("pulsar", "amplitude", "realisation", "parameter")
    assert list(a["pulsar"].values) == [p.stem for p, _ in pairs]
    assert list(c["pulsar"].values) == sorted(p.stem for p, _ in pairs)
    assert a.attrs["executor"] == "single" and a.attrs["n_tasks"] == 2
    for k in ("offset", "chi2", "wrms", "formal_error"):
        np.testing.assert_array_equal(a[k].values, b[k].values)
        np.testing.assert_array_equal(c[k].values, d[k].values)
    assert not pathlib.Path(str(o1) + ".parts").exists()


def test_cli_single_par_tim_pair_keeps_single_pulsar_mode(tmp_path):
    xr = pytest.importorskip("xarray")
    from jaxtiming.cli import main
    from jaxtiming.simulate.synthetic import synthetic_array

    par, tim = _write_pair(tmp_path, synthetic_array(1, span_yr=5.0, cadence_days=60.0)[0])
    out = tmp_path / "one.nc"
    assert main(["sweep", "--par", str(par), "--tim", str(tim), "--amplitudes", "1e-14", "--realisations", "50",
                 "--sources", "100", "--workers", "1", "-o", str(out)]) == 0
    ds = xr.open_dataset(out)
    assert ds["offset"].dims == ("amplitude", "realisation", "parameter") and ds.attrs["executor"] == "single"


@pytest.mark.parametrize("args, message", [
    (["--par", "x.par", "--tim", "x.tim", "--par", "a.par"], "--par and --tim must come in pairs"),
    (["--array", "missing.toml"], "missing.toml: cannot read the array file"),
    (["--array", "bad.toml"], "bad.toml: [[pulsar]] number 1 needs both par and tim"),
    (["--par", "a.par", "--tim", "a.tim", "--dask", "local:0"], "--dask 'local:0'"),
    (["--array", "lone"], "lone: cannot pair par/tim files: b.par has no tim file b*.tim"),
    (["--array", "empty"], "empty: no par/tim pairs in this directory"),
])
def test_cli_array_errors(tmp_path, capsys, monkeypatch, args, message):
    from jaxtiming.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text('[[pulsar]]\npar = "a.par"\n')
    for d, names in (("lone", ("a.par", "a.tim", "b.par")), ("empty", ())):
        (tmp_path / d).mkdir()
        for n in names:
            (tmp_path / d / n).write_text("")
    assert main(["sweep", *args, "-o", "o.nc"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


def test_bad_configuration():
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.montecarlo import sweep_array

    with pytest.raises(JaxtimingError, match="plane-wave"):
        sweep_array([], _cfg(generator="fourier"))
    with pytest.raises(JaxtimingError, match="at least one pulsar"):
        sweep_array([], _cfg())


def test_several_spectra(tmp_path, small):
    """Several spectral models in one run: a leading spectrum axis; spectrum 0 equals the
    single-spectrum run (its random numbers depend only on (seed, 0, amplitude, block))."""
    xr = pytest.importorskip("xarray")
    from jaxtiming.io.array_spec import write_array_results
    from jaxtiming.montecarlo import sweep_array

    ps, kk = small
    cfg = _cfg(realisations=50)
    one = sweep_array(ps, cfg, kernel=kk, devices=1)
    two = sweep_array(ps, cfg, kernel=kk, devices=1, spectra=("powerlaw", "ultralow"))
    assert two["offset"].shape == (2, 4, 3, 50, 10) and two["chi2"].shape == (2, 4, 3, 50)
    _assert_identical(one, {k: two[k][0] for k in KEYS}, "spectrum 0")
    assert not np.allclose(two["offset"][1], two["offset"][0])
    path = tmp_path / "s.nc"
    write_array_results(path, two, config_json=cfg.to_json(), seed=cfg.seed, inputs={})
    ds = xr.open_dataset(path)
    assert ds["offset"].dims == ("spectrum", "pulsar", "amplitude", "realisation", "parameter")
    assert list(ds["spectrum"].values) == ["powerlaw", "ultralow"] and ds.attrs["n_tasks"] == 6
