"""The fixed sample of shared par and tim files that the default run reads file by file.

``test_par.py`` and ``test_tim.py`` check every reader guarantee on each file of
``PAR_SAMPLE``/``TIM_SAMPLE`` (paths relative to ``$JAXTIMING_SHARED/data``), and
``test_fuzz_readers.py`` seeds its mutations from their first lines.  The sample is a literal
tuple, so it does not change when a data folder is added; one to three files per data folder,
chosen to cover each format feature the readers handle:

* the paper's sets: the IPTA DR2 J0437-4715 (T2 binary, TCB converted; its tim is two
  ``INCLUDE``\\ s), the PPTA legacy tim of 2847 TOAs, PPTA DR1E J0437/J1713, the IPTA J1713 par
  (par only) and the Zhu et al. 21-year J1713 (T2 binary in TDB);
* NANOGrav 9-year (DD B1855+09; ELL1, ecliptic J1909-3744), 11-year J1713 (DDK, ecliptic),
  12.5-year narrowband (ELL1H J1853+1303) and wideband (DDK J1713+0747, ``-pp_dm`` flags);
* examples_small: tempo2 examples (no binary in TCB; no UNITS; DDH), PINT's B1855+09 DD (TAI
  clock) and the Princeton fixed-column tim (must be refused with its message);
* pint_reference: the PINT-input and PINT-written pars and the J1713-like tim.

Every shared file (``rglob``, a number that grows with the data) is read under the ``slow``
marker (``JAXTIMING_SLOW=1``) by the ``*_every_shared_*`` tests.  A sample file missing from the
shared data skips with its path as the reason; it never silently drops out of the run.
"""
import pytest

from conftest import DATA

PAR_SAMPLE = (
    "J0437-4715_IPTADR2/J0437-4715.IPTADR2.par",
    "J0437-4715_PPTA_DR1E/J0437-4715.par",
    "J1713+0747_IPTADR2_par_only/J1713+0747.par",
    "J1713+0747_NANOGrav_11yv0_short/J1713+0747_NANOGrav_11yv0_short.gls.par",
    "J1713+0747_PPTA_DR1E/J1713+0747.par",
    "J1713+0747_Zhu2015_21yr/1713.Feb.T2.par",
    "NANOGrav_9yv1/B1855+09_NANOGrav_9yv1.gls.par",
    "NANOGrav_9yv1/J1909-3744_NANOGrav_9yv1.gls.par",
    "NANOGrav_12yv4/narrowband/par/J1853+1303_NANOGrav_12yv4.gls.par",
    "NANOGrav_12yv4/wideband/par/J1713+0747_NANOGrav_12yv4.wb.gls.par",
    "examples_small/pint_B1855+09_NANOGrav_dfg+12_DD/B1855+09_NANOGrav_dfg+12_TAI.par",
    "examples_small/tempo2_example1_J1028-5819/example1.par",
    "examples_small/tempo2_test1_test2/test1.par",
    "examples_small/tempo2_test3_J1017-7156_DDH/test3.par",
    "pint_reference/J0437_like.input.par",
    "pint_reference/J1713_like.pint_written.par",
)

TIM_SAMPLE = (
    "J0437-4715_IPTADR2/J0437-4715.IPTADR2.tim",
    "J0437-4715_IPTADR2/tims/J0437-4715_ppta_legacy.tim",
    "J0437-4715_PPTA_DR1E/J0437-4715.tim",
    "J1713+0747_NANOGrav_11yv0_short/J1713+0747_small.tim",
    "J1713+0747_PPTA_DR1E/J1713+0747.tim",
    "J1713+0747_Zhu2015_21yr/1713.Feb.T2.tim",
    "NANOGrav_9yv1/B1855+09_NANOGrav_9yv1.tim",
    "NANOGrav_12yv4/narrowband/tim/J1853+1303_NANOGrav_12yv4.tim",
    "NANOGrav_12yv4/wideband/tim/J1713+0747_NANOGrav_12yv4.wb.tim",
    "examples_small/pint_B1855+09_NANOGrav_dfg+12_DD/B1855+09_NANOGrav_dfg+12.tim",
    "examples_small/pint_NGC6440E_princeton/NGC6440E.tim",
    "examples_small/tempo2_example1_J1028-5819/example1.tim",
    "examples_small/tempo2_test1_test2/test2.tim",
    "examples_small/tempo2_test3_J1017-7156_DDH/test3.tim",
    "pint_reference/J1713_like.tim",
)


def every_shared(suffix):
    """Every shared ``*.<suffix>`` file (``scripts/`` folders excluded), sorted; [] without data."""
    return sorted(p for p in DATA.rglob(f"*.{suffix}") if "scripts" not in p.parts) if DATA.is_dir() else []


def sample_params(sample):
    """The sample as pytest parameters (id = relative path); a missing file skips with its path."""
    out = []
    for rel in sample:
        path = DATA / rel
        marks = () if path.is_file() else (pytest.mark.skip(reason=f"sample file not in the shared data: {path}"),)
        out.append(pytest.param(path, id=rel, marks=marks))
    return out


def existing(sample):
    """The sample files that exist (for seeding the fuzzers)."""
    return [DATA / rel for rel in sample if (DATA / rel).is_file()]
