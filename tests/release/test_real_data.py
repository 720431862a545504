"""The paper's real data with the paper's parameter sets: our formal errors beside Tables 1–2.

J0437-4715: the PPTA legacy TOAs (the paper's own set, 2847 TOAs), with a JUMP between the 13
``-f`` backend groups (the largest held as reference).  J1713+0747: PPTA DR1E cut at MJD ≤
54546.81 (442 TOAs; the paper's 392-TOA set is not public as such), JUMPs per ``-f`` group.
The TOA uncertainties are those of the tim files (T2EFAC/T2EQUAD applied); formal errors
unscaled.  The ratio ours/paper must lie in 0.5–2 for every parameter, except where a switch
shows the cause (asserted below):

* J0437 F0 (2.1): the 12 backend JUMPs, whose groups start and stop at different epochs, take
  a linear trend each; without them the F0 ratio is 1.4.
* J1713 DM (2.7): JUMPs per ``-f`` group make each band's offset free, so DM is left with the
  frequency spread inside the 20-cm band; on the 20-cm TOAs without JUMPs the ratio is 1.0.
* J1713 ECC (0.44): the DR1E set's precise 2005–2008 TOAs (PDFB, WBCORR and 10-cm backends,
  0.2–0.3 µs) dominate the eccentricity; the paper's 392-TOA set is weighted differently.
  Without the TOAs after MJD 53500 the ECC ratio is 0.87 (M2 0.93);
  20-cm only or without JUMPs changes nothing (0.41–0.47).
"""

import warnings

import numpy as np

from conftest import DATA

ALLOWED = (0.5, 2.0)


def _errors(psr_name, tim, jumps=True):
    from jaxtiming.fit import formal_errors, wls_factor
    from jaxtiming.pulsar import load_pulsar, with_flag_jumps
    from jaxtiming.simulate.builtin import read_builtin_par

    par = read_builtin_par(psr_name)
    if jumps:
        par = with_flag_jumps(par, tim, "f")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(par, tim)
    fe = np.asarray(formal_errors(wls_factor(psr.design_matrix(), psr.sigma_s)))
    return dict(zip(psr.fit_names, fe))


def _ratios(psr_name, errors):
    from jaxtiming.simulate.ellis2012 import published_error, published_table

    tab = published_table(psr_name)
    return {k: errors[k] / published_error(psr_name, k) for k in errors if k in tab and isinstance(tab[k], dict)}


def _tim(name, cut=None, band=None):
    from jaxtiming.io.tim import read_tim
    from jaxtiming.pulsar import select_tim

    tim = read_tim(DATA / name)
    mask = np.ones(len(tim.names), dtype=bool)
    if cut is not None:
        mask &= tim.mjd <= cut
    if band is not None:
        mask &= (tim.freq_mhz > band[0]) & (tim.freq_mhz < band[1])
    return select_tim(tim, mask)


def _report(psr_name, ratios, errors):
    from jaxtiming.simulate.ellis2012 import published_error

    print(f"\n{psr_name}: parameter  ours  paper(Tempo2)  ratio")
    for k, r in ratios.items():
        print(f"  {k:6s} {errors[k]:.3e} {published_error(psr_name, k):.3e} {r:.2f}")


def test_j0437_formal_errors_against_table1(shared_data):
    tim = _tim("J0437-4715_IPTADR2/tims/J0437-4715_ppta_legacy.tim")
    assert len(tim.names) == 2847
    err = _errors("J0437-4715", tim)
    ratios = _ratios("J0437-4715", err)
    _report("J0437-4715", ratios, err)
    assert len(ratios) == 18            # every Table 1 row but XDOT (separate fit)
    outside = {k for k, r in ratios.items() if not ALLOWED[0] <= r <= ALLOWED[1]}
    assert outside <= {"F0"}, outside
    # the switch: without the backend JUMPs, F0 falls inside the range
    r_nojump = _ratios("J0437-4715", _errors("J0437-4715", tim, jumps=False))
    assert ALLOWED[0] <= r_nojump["F0"] <= ALLOWED[1]


def test_j1713_formal_errors_against_table2(shared_data):
    tim = _tim("J1713+0747_PPTA_DR1E/J1713+0747.tim", cut=54546.81)
    assert len(tim.names) == 442
    err = _errors("J1713+0747", tim)
    ratios = _ratios("J1713+0747", err)
    _report("J1713+0747", ratios, err)
    assert len(ratios) == 17            # Table 2 has no OMDOT; XDOT is a separate fit
    outside = {k for k, r in ratios.items() if not ALLOWED[0] <= r <= ALLOWED[1]}
    assert outside <= {"DM", "ECC"}, outside
    # the DM switch: 20-cm TOAs, no per-group JUMPs
    t20 = _tim("J1713+0747_PPTA_DR1E/J1713+0747.tim", cut=54546.81, band=(1100.0, 1800.0))
    r20 = _ratios("J1713+0747", _errors("J1713+0747", t20, jumps=False))
    assert ALLOWED[0] <= r20["DM"] <= ALLOWED[1]
    # the ECC switch: without the precise TOAs after MJD 53500
    early = _tim("J1713+0747_PPTA_DR1E/J1713+0747.tim", cut=53500.0)
    r_early = _ratios("J1713+0747", _errors("J1713+0747", early))
    assert ALLOWED[0] <= r_early["ECC"] <= ALLOWED[1]
