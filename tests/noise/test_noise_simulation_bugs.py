"""Regression tests of issue 21 item 4: the par file's white noise in ``inject`` and ``fake``.

1. ``inject -o OUT.tim`` wrote the σ after the par file's T2EFAC (1.0 µs → 2.0 µs written,
   4.0 µs on reading back): the tim written must keep the tim file's σ, bit for bit.
2. ``fake`` drew white noise at the raw σ, ignoring EFAC/EQUAD: the draws must have the noise
   model's σ.  Statistical check: for N TOAs, Σ (r/σ_model)² / N has mean 1 and sd √(2/N);
   it must lie within ``Z`` = 5 sd of 1 (the old behaviour, EFAC 3, gives 1/9).
"""

import math
import warnings
from dataclasses import replace

import numpy as np

from conftest import PINT_REF

Z = 5.0


def _par_tim(tmp_path, efac):
    from jaxtiming.io.tim import read_tim, write_tim

    par = tmp_path / "efac.par"
    par.write_text((PINT_REF / "J1713_like.input.par").read_text() + f"T2EFAC -be X {efac}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = read_tim(PINT_REF / "J1713_like.tim")
    n = len(t)
    t = replace(t, flags=tuple({**f, "be": "X"} for f in t.flags), error_us=np.full(n, 1.0),
                error_us_raw=np.full(n, 1.0))
    tim = tmp_path / "raw.tim"
    write_tim(t, tim)
    return par, tim


def test_inject_tim_keeps_raw_uncertainties(tmp_path, shared_data):
    from jaxtiming.cli import main
    from jaxtiming.io.tim import read_tim
    from jaxtiming.pulsar import load_pulsar

    par, tim = _par_tim(tmp_path, 2.0)
    out = tmp_path / "out.tim"
    assert main(["inject", "--par", str(par), "--tim", str(tim), "--amplitude", "1e-14",
                 "--sources", "20", "--seed", "1", "-o", str(out)]) == 0
    a, b = read_tim(tim), read_tim(out)
    assert np.array_equal(a.error_us, b.error_us) and np.all(b.error_us == 1.0)
    assert np.array_equal(a.error_us_raw, b.error_us_raw)
    assert a.flags == b.flags
    assert np.array_equal(a.freq_mhz, b.freq_mhz)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p0, p1 = load_pulsar(par, tim), load_pulsar(par, out)
        again = load_pulsar(p0.par, p0.tim)              # loading psr.tim again: EFAC once
    for p in (p0, p1, again):
        assert np.all(np.asarray(p.sigma_s) == 2.0e-6)


def test_fake_draws_at_the_noise_model_sigma(tmp_path, shared_data):
    from jaxtiming.io.par import read_par
    from jaxtiming.io.tim import read_tim
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.simulate.fake import fake_toas

    efac = 3.0
    par, tim = _par_tim(tmp_path, efac)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parf, timf = read_par(str(par)), read_tim(tim)
        out, _ = fake_toas(parf, timf, noise=True, seed=5)
        r = load_pulsar(parf, out).residuals()
    n = len(r)
    stat = np.sum((r / (efac * 1e-6)) ** 2) / n
    print(f"\nΣ(r/σ_model)²/N = {stat:.3f} (expect 1 ± {math.sqrt(2 / n):.3f}; raw σ would give {1 / efac**2:.3f})")
    assert abs(stat - 1) < Z * math.sqrt(2 / n)
    assert np.array_equal(out.error_us, timf.error_us)        # the tim file keeps raw σ


def test_fake_correlated_noise_is_the_noise_models_draw(tmp_path, shared_data):
    """fake(correlated=True) − fake(correlated=False), same seed (same white draw), equals the
    red draw of the par file's noise model, up to the Doppler factor by which a shift of
    arrival time becomes residual (``DOPPLER``: Earth's orbit 0.994e-4 + rotation 0.016e-4 +
    J1713's orbit 2π a₁/P_b = 0.347e-4, so 1.36e-4) plus 1 ns (the 1e-10 s convergence floor
    of each of the two fakes, and the residuals' rounding)."""
    import jax

    from jaxtiming.io.par import read_par
    from jaxtiming.io.tim import read_tim
    from jaxtiming.noise import draw_noise, noise_from_par, noise_model_for
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.simulate.fake import fake_toas

    par, tim = _par_tim(tmp_path, 1.0)
    par.write_text(par.read_text() + "TNRedAmp -12.5\nTNRedGam 4.0\nTNRedC 10\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parf, timf = read_par(str(par)), read_tim(tim)
        a, _ = fake_toas(parf, timf, noise=True, seed=3)
        b, _ = fake_toas(parf, timf, noise=True, seed=3, correlated=True)
        ra, rb = load_pulsar(parf, a).residuals(), load_pulsar(parf, b).residuals()
        p0 = load_pulsar(parf, timf)
    want = np.asarray(draw_noise(jax.random.PRNGKey(3), noise_model_for(p0, noise_from_par(parf)), ("red",))["red"])
    assert np.std(want) > 1e-6                            # the red noise is well above the white
    DOPPLER = 1.36e-4
    assert np.max(np.abs((rb - ra) - want)) < DOPPLER * np.max(np.abs(want)) + 1e-9
