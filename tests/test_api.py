"""The package-level API: every exported name is the object of its home module, also after every
module of the package is imported; the cache registry empties every cache."""

import importlib
import inspect
import pkgutil
import sys

import jaxtiming as jt

#: the names that ``import jaxtiming`` binds eagerly, with their home modules
_EAGER = {"JaxtimingError": "jaxtiming.errors", "ParseError": "jaxtiming.errors", "ModelError": "jaxtiming.errors",
          "FitError": "jaxtiming.errors", "DegenerateFitError": "jaxtiming.errors",
          "clear_caches": "jaxtiming.caches"}


def _import_every_module():
    """Import every subpackage and module of jaxtiming (imports only: nothing is compiled)."""
    errors = []
    names = [m.name for m in pkgutil.walk_packages(jt.__path__, "jaxtiming.", onerror=errors.append)]
    for name in names:
        importlib.import_module(name)
    assert not errors, errors
    assert {"jaxtiming.fit.fitter", "jaxtiming.predict.wls", "jaxtiming.montecarlo._sweep"} <= set(names)
    return names


def test_every_exported_name_is_its_home_modules_object():
    """After every module is imported (so that every subpackage has been bound as an attribute of
    its parent where Python would bind it), each name of ``jaxtiming.__all__`` is the very object
    of the module ``jaxtiming._LAZY`` (or the eager imports) names as its home, and an exported
    function or class is the object its defining module (``__module__``) holds under its name."""
    _import_every_module()
    assert set(jt.__all__) == set(jt._LAZY) | set(_EAGER) | {"__version__"}
    assert isinstance(jt.__version__, str) and jt.__version__
    for name in jt.__all__:
        if name == "__version__":
            continue
        obj = getattr(jt, name)
        home = importlib.import_module(jt._LAZY.get(name) or _EAGER[name])
        assert obj is getattr(home, name), name
        assert not inspect.ismodule(obj), f"jaxtiming.{name} is a module"
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert getattr(sys.modules[obj.__module__], obj.__name__) is obj, name


def test_fit_predict_sweep_are_the_functions_after_every_import():
    """``jt.fit``, ``jt.predict`` and ``jt.sweep`` are the functions of their defining modules,
    not the packages of the same name, once every module (those packages included) is imported."""
    _import_every_module()
    from jaxtiming.fit.fitter import fit
    from jaxtiming.montecarlo import sweep
    from jaxtiming.predict.wls import predict

    assert jt.fit is fit and inspect.isfunction(fit)
    assert jt.predict is predict and inspect.isfunction(predict)
    assert jt.sweep is sweep and inspect.isfunction(sweep)
    assert sys.modules["jaxtiming.fit"].fit is fit and sys.modules["jaxtiming.predict"].predict is predict


def test_sweep_is_the_function_after_the_montecarlo_package_is_imported():
    """``jaxtiming.sweep`` is the function (no module of that name shadows it), before and after
    the Monte-Carlo package and its private modules are imported."""
    import inspect

    import jaxtiming.montecarlo
    import jaxtiming.montecarlo._sweep  # noqa: F401

    assert inspect.isfunction(jt.sweep) and jt.sweep is jaxtiming.montecarlo.sweep
    # (that the function runs and what it returns: tests/montecarlo/test_sweep.py)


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


def test_with_jumps_equals_a_pulsar_loaded_with_those_jumps():
    """Pulsar.with_jumps (regrouped JUMPs, no reloading): the same design matrix and residuals
    as the files loaded with one JUMP per merged group (a new tim flag, ``with_flag_jumps``) and
    the old JUMPs removed (their values are 0 here); the old JUMPs leave the fit but stay in the
    model; empty masks are dropped, covering masks lose the largest, a wrong shape is an error."""
    import dataclasses

    import numpy as np
    import pytest

    from jaxtiming.errors import ModelError
    from jaxtiming.pulsar import load_pulsar, with_flag_jumps

    def instrument(group):     # RECEIVER_BACKEND -> the backend (cpsr2m/n, CPSR2m/n: one CPSR2)
        be = group.partition("_")[2].upper()
        return "CPSR2" if be.startswith("CPSR2") else be

    psr = jt.builtin_pulsar("J1713+0747")
    lab = np.array([instrument(fl["f"]) for fl in psr.tim.flags])
    masks = {k: lab == k for k in np.unique(lab)}
    a = psr.with_jumps({**masks, "empty": np.zeros(len(lab), bool)})
    tim2 = dataclasses.replace(psr.tim, flags=tuple({**fl, "inst": k} for fl, k in zip(psr.tim.flags, lab)))
    par0 = dataclasses.replace(psr.par, jumps=(),
                               params={k: v for k, v in psr.par.params.items() if not k.startswith("JUMP")},
                               fit=frozenset(k for k in psr.par.fit if not k.startswith("JUMP")))
    b = load_pulsar(with_flag_jumps(par0, tim2, "inst"), tim2)
    ja = [n for n in a.fit_names if n.startswith("JUMP")]
    jb = [n for n in b.fit_names if n.startswith("JUMP")]
    assert len(ja) == len(jb) == len(masks) - 1           # the largest group is the reference
    assert not set(ja) & set(psr.spec.jumps) and set(psr.spec.jumps) <= set(a.spec.jumps)
    Ma, Mb = a.design_matrix(), b.design_matrix()
    col_a = dict(zip(a.fit_names, Ma.T))
    col_b = dict(zip(b.fit_names, Mb.T))
    for n in a.fit_names:
        if not n.startswith("JUMP"):
            np.testing.assert_allclose(col_a[n], col_b[n], rtol=1e-12, atol=0)
    for x, y in zip(ja, jb):
        np.testing.assert_allclose(col_a[x], col_b[y], rtol=1e-12, atol=0)
    assert np.array_equal(a.residuals(), psr.residuals())
    with pytest.raises(ModelError, match="shape"):
        psr.with_jumps({"bad": np.ones(3, bool)})


def test_clear_caches_empties_every_registered_cache():
    """After a pulsar is built and swept, some registered caches hold entries; clear_caches()
    reports them and leaves every cache empty."""
    from jaxtiming.caches import cache_info

    psr = jt.builtin_pulsar("J1713+0747")
    jt.sweep(psr, jt.SweepConfig(amplitudes=(1e-14,), realisations=2, sources=10))
    before = cache_info()
    assert sum(before.values()) > 0
    dropped = jt.clear_caches()
    assert dropped == before
    assert set(cache_info().values()) == {0}


def test_fingerprint_is_by_content():
    import numpy as np

    from jaxtiming.caches import fingerprint

    a = np.arange(5.0)
    assert fingerprint(a, {"x": 1}) == fingerprint(a.copy(), {"x": 1})
    assert fingerprint(a) != fingerprint(a + 1e-16 * 0 + np.array([0, 0, 0, 0, 1e-12]))
    assert fingerprint(np.array(["a", "b"], dtype=object)) == fingerprint(np.array(["a", "b"], dtype=object))
    assert fingerprint(np.array(["a", "b"], dtype=object)) != fingerprint(np.array(["a", "c"], dtype=object))
