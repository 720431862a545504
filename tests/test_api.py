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
