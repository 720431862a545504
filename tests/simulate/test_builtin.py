"""The built-in pulsars' schedules: their epoch densities come from the public data, and the
synthesised TOAs follow them."""

import numpy as np
import pytest

import jaxtiming  # noqa: F401


def test_stored_epoch_densities_equal_the_derivation(shared_data):
    """jaxtiming/data/builtin_epochs.json is what `python -m jaxtiming.simulate.builtin_epochs` derives
    from the shared public sets (same files by SHA-256, same counts and errors)."""
    from jaxtiming.simulate.builtin_epochs import derive, load_epochs

    assert derive(shared_data) == load_epochs()


def test_epoch_density_counts_days_toas_and_errors():
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.simulate.builtin_epochs import epoch_density
    from jaxtiming.simulate.fake import make_timfile

    mi = np.array([60000, 60000, 60001, 60020, 60020])
    tim = make_timfile(mi, np.full(5, 0.25), freq_mhz=1400.0, error_us=np.array([1.0, 1.0, 2.0, 0.5, 0.5]),
                       flags=[{"f": "a"}] * 3 + [{"f": "b"}] * 2)
    d = epoch_density(tim, "f", 15)
    # 60000 // 15 = 4000; three TOAs of a on 2 days, rms sqrt(3 / (1 + 1 + 1/4)) = 1.1547
    assert d == {"a": [[4000, 2, 3, 1.155]], "b": [[4001, 1, 2, 0.5]]}
    bad = make_timfile(mi[:2], np.zeros(2), freq_mhz=1400.0, error_us=1.0, flags=[{"f": "a"}, {}])
    with pytest.raises(JaxtimingError, match="-f flag"):
        epoch_density(bad, "f")


@pytest.mark.parametrize("name", ["J0437-4715", "J1713+0747"])
def test_builtin_schedule_follows_the_density(name):
    """The paper's TOA count, MJD range and weighted rms; every group's TOA count as the density
    says (J0437-4715: exactly; J1713+0747 thinned at random from DR1E's 440 to 392, so within
    5 hypergeometric σ); every group's mean epoch within one bin (15 d) of the density's (where
    nothing is thinned); no group observes outside the bins the density gives it (± one bin: the final
    stretch onto the published MJD range moves a TOA by < 3 d)."""
    from jaxtiming.simulate.builtin import builtin_schedule
    from jaxtiming.simulate.builtin_epochs import load_epochs
    from jaxtiming.simulate.ellis2012 import published_table

    tab = published_table(name)
    tim = builtin_schedule(name)
    dens = load_epochs()[name]
    W = dens["bin_days"]
    mjd = np.asarray(tim.mjd)
    assert len(mjd) == tab["ntoa"]
    assert np.isclose(mjd.min(), tab["mjd_range"][0]) and np.isclose(mjd.max(), tab["mjd_range"][1])
    err = np.asarray(tim.error_us)
    assert np.isclose(np.sqrt(len(err) / np.sum(err**-2.0)), tab["rms_us"], rtol=1e-12)
    groups = np.array([f["f"] for f in tim.flags])
    total = sum(r[2] for rows in dens["groups"].values() for r in rows)
    frac = tab["ntoa"] / total
    for g, rows in dens["groups"].items():
        rows = np.array(rows, dtype=float)
        want = rows[:, 2].sum()
        m = groups == g
        got = np.count_nonzero(m)
        sd = np.sqrt(want * frac * (1 - frac) * (total - want) / max(total - 1, 1))
        assert abs(got - want * frac) <= 5 * sd + 1e-9, (g, got, want * frac)
        if got == 0:
            continue
        if frac == 1.0:                 # not thinned: the mean epoch is the density's
            centre = np.sum((rows[:, 0] + 0.5) * W * rows[:, 2]) / want
            assert abs(mjd[m].mean() - centre) < W, (g, mjd[m].mean(), centre)
        bins = set(rows[:, 0].astype(int))
        allowed = bins | {b - 1 for b in bins} | {b + 1 for b in bins}
        assert set((np.floor(mjd[m]) // W).astype(int)) <= allowed, g


def test_other_draws_differ_and_the_default_is_fixed():
    from jaxtiming.simulate.builtin import builtin_schedule

    a, b, c = (builtin_schedule("J1713+0747", seed=s) for s in (None, None, 1))
    np.testing.assert_array_equal(a.mjd, b.mjd)
    assert not np.array_equal(a.mjd, c.mjd)
