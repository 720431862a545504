"""Spectra: closed forms, the broken power law, normalisations, the model file and parsing."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtiming  # noqa: F401  (float64)
from jaxtiming.constants import DAY_S, F_YR
from jaxtiming.gwb.spectra import (
    BANDS,
    Spectrum,
    as_spectrum,
    band_from,
    broken_powerlaw,
    broken_powerlaw_h0,
    hc_powerlaw,
    load_models,
    psd_from_hc,
    red_noise_psd,
    spectrum_from_string,
    tempo2_default_band,
    white_noise,
)

A = 1e-15
F = np.logspace(-12, -5, 301)
SVC08_PROVENANCE = "widely quoted as SVC08's fiducial fit (source not confirmed)"


def test_powerlaw_closed_form():
    assert float(hc_powerlaw(F_YR, A)) == pytest.approx(A, rel=1e-15)
    np.testing.assert_allclose(hc_powerlaw(F, A), A * (F / F_YR) ** (-2 / 3), rtol=1e-14)
    np.testing.assert_allclose(hc_powerlaw(F, A, -0.5), A * (F / F_YR) ** (-0.5), rtol=1e-14)


@pytest.mark.parametrize("f0", [1e-8, 3.72e-8, 1e-7])
@pytest.mark.parametrize("gamma", [-1.5, -1.08, -0.5])
def test_broken_powerlaw(f0, gamma):
    """Power law below fc, continuous at fc, SVC08 closed form above (robustness grid of gwb.md
    Sect. 3: f0 in [1e-8, 1e-7] Hz, gamma in [-1.5, -0.5])."""
    fc, alpha = 1e-8, -2 / 3
    hc = np.asarray(broken_powerlaw(F, A, f0, gamma))
    low = F < fc
    np.testing.assert_array_equal(hc[low], np.asarray(hc_powerlaw(F[low], A)))
    h0 = A * (fc / F_YR) ** alpha * (fc / f0) ** (-alpha) * (1 + fc / f0) ** (-gamma)
    assert float(broken_powerlaw_h0(A, f0, gamma)) == pytest.approx(h0, rel=1e-14)
    np.testing.assert_allclose(hc[~low], h0 * (F[~low] / f0) ** alpha * (1 + F[~low] / f0) ** gamma,
                               rtol=1e-13)
    # continuity at fc: both sides of the switch, at fc and one ulp below it
    below = float(broken_powerlaw(np.nextafter(fc, 0.0), A, f0, gamma))
    at = float(broken_powerlaw(fc, A, f0, gamma))
    assert at == pytest.approx(float(hc_powerlaw(fc, A)), rel=1e-13)
    assert below == pytest.approx(at, rel=1e-13)


def test_psd_normalisations():
    hc = hc_powerlaw(F, A)
    P = psd_from_hc(F, hc)
    np.testing.assert_allclose(P, A**2 * (F / F_YR) ** (-4 / 3) / (12 * np.pi**2 * F**3), rtol=1e-14)
    # enterprise convention with gamma = 3 - 2 alpha equals h_c^2/(12 pi^2 f^3)
    for alpha in (-2 / 3, -0.25, -1.0):
        np.testing.assert_allclose(red_noise_psd(F, A, 3 - 2 * alpha),
                                   psd_from_hc(F, hc_powerlaw(F, A, alpha)), rtol=1e-12)
    np.testing.assert_allclose(white_noise(F, 1e-7, 86400.0), 2 * 1e-14 * 86400.0 * np.ones_like(F))


def test_spectrum_dataclass_and_transforms():
    s = Spectrum()
    assert hash(s) == hash(Spectrum()) and s == Spectrum()
    red = Spectrum("red", gamma=13 / 3)
    np.testing.assert_allclose(red.hc(F, A), s.hc(F, A), rtol=1e-12)
    np.testing.assert_allclose(s.psd(F, A), psd_from_hc(F, s.hc(F, A)), rtol=1e-15)

    @jax.jit
    def loud(a):
        return jnp.sum(s.psd(jnp.asarray(F), a))
    assert float(loud(A)) == pytest.approx(float(jnp.sum(s.psd(F, A))), rel=1e-14)
    # static under jit, vmap over amplitude, grad in f and A
    f_static = jax.jit(lambda f, a, spec: spec.hc(f, a), static_argnums=2)
    assert float(f_static(1e-8, A, s)) == pytest.approx(float(s.hc(1e-8, A)))
    v = jax.vmap(lambda a: s.hc(F, a))(jnp.array([1e-15, 2e-15]))
    np.testing.assert_allclose(v[1], 2 * v[0], rtol=1e-15)
    broken = load_models()["svc08"]
    g = jax.grad(lambda f: broken.hc(f, A))(2e-8)
    eps = 1e-13
    fd = (float(broken.hc(2e-8 + eps, A)) - float(broken.hc(2e-8 - eps, A))) / (2 * eps)
    assert float(g) == pytest.approx(fd, rel=1e-5)
    assert float(jax.grad(lambda a: s.hc(1e-8, a))(A)) == pytest.approx(float(s.hc(1e-8, 1.0)), rel=1e-14)
    with pytest.raises(ValueError):
        Spectrum("broken", f0=1e-8)
    with pytest.raises(ValueError):
        Spectrum("exotic")


def test_packaged_model_is_the_one_quoted_fit():
    models = load_models()
    assert list(models) == ["svc08"]
    m = models["svc08"]
    assert (m.kind, m.h0, m.f0, m.gamma, m.fc) == ("broken", 1.93e-15, 3.72e-8, -1.08, 1e-8)
    assert m.alpha == pytest.approx(-2 / 3, rel=1e-15)
    assert m.provenance == SVC08_PROVENANCE


def test_user_model_file(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('[models.vhm_user]\nf0 = 5e-8\ngamma = -1.2\nprovenance = "my reading"\n')
    models = load_models(p)
    assert set(models) == {"svc08", "vhm_user"}
    assert models["vhm_user"].provenance == "my reading" and models["vhm_user"].alpha == -2 / 3
    assert spectrum_from_string("broken:vhm_user", path=p).f0 == 5e-8
    clash = tmp_path / "clash.toml"
    clash.write_text("[models.svc08]\nf0 = 1e-8\ngamma = -1\n")
    with pytest.raises(ValueError, match="already defined"):
        load_models(clash)
    bad = tmp_path / "bad.toml"
    bad.write_text("[models.x]\nf0 = 1e-8\n")
    with pytest.raises(ValueError, match="lacks gamma"):
        load_models(bad)
    with pytest.raises(ValueError, match="not found"):
        load_models(tmp_path / "missing.toml")


def test_spectrum_from_string():
    assert spectrum_from_string("powerlaw") == Spectrum()
    assert spectrum_from_string("powerlaw:-0.5").alpha == -0.5
    assert spectrum_from_string("red:3.5").gamma == 3.5
    assert spectrum_from_string("ultralow").band == BANDS["ultralow"] == (1e-12, 1e-9)
    assert spectrum_from_string("normal").band == BANDS["normal"] == (1e-9, 1e-7)
    assert spectrum_from_string("broken:svc08").provenance == SVC08_PROVENANCE
    with pytest.raises(ValueError, match=r"known: \['svc08'\]"):
        spectrum_from_string("broken:VHM")
    with pytest.raises(ValueError, match="cannot parse"):
        spectrum_from_string("nonsense")
    assert as_spectrum("powerlaw") == Spectrum()


def test_bands():
    span = 10 * 365.25 * DAY_S
    flo, fhi = tempo2_default_band(span)
    assert flo == pytest.approx(0.01 / span) and fhi == pytest.approx(1 / 86400)
    assert band_from(None, span) == (flo, fhi)
    assert band_from("normal") == (1e-9, 1e-7)
    assert band_from([1e-9, 1e-8]) == (1e-9, 1e-8)
    for bad in ((1e-8, 1e-9), "weird"):
        with pytest.raises(ValueError):
            band_from(bad)
    with pytest.raises(ValueError):
        band_from(None)
    assert math.isclose(1 / F_YR, 365.25 * 86400)
