"""The package-level API: every lazily exported name resolves, also after its module is imported."""

import jaxtiming as jt


def test_every_exported_name_resolves():
    for name in jt.__all__:
        assert getattr(jt, name) is not None


def test_sweep_stays_callable_after_its_module_is_imported():
    import jaxtiming.sweep  # noqa: F401  (sets the package attribute to the module)

    cfg = jt.SweepConfig(amplitudes=(1e-14,), realisations=2, sources=10)
    psr = jt.builtin_pulsar("J1713+0747")
    out = jt.sweep(psr, cfg)
    assert out["offset"].shape == (1, 2, len(psr.fit_names))


def test_with_fit_equals_a_reloaded_pulsar():
    """Pulsar.with_fit changes only the fitted columns: its design matrix equals that of the
    same files loaded with that fit list (exactly: the same model and data), and an unknown
    name is a one-line error."""
    import numpy as np
    import pytest

    from jaxtiming.errors import ModelError
    from jaxtiming.pulsar import load_pulsar

    psr = jt.builtin_pulsar("J1713+0747")
    fit = tuple(n for n in psr.fit_names if n != "Offset") + ("XDOT",)
    a = psr.with_fit(fit)
    b = load_pulsar(psr.par, psr.tim, fit=fit)
    assert a.fit_names == b.fit_names
    assert np.array_equal(a.design_matrix(), b.design_matrix())
    with pytest.raises(ModelError, match="NOPE"):
        psr.with_fit(("F0", "NOPE"))
