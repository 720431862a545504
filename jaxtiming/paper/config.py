"""What `jaxtiming paper` computes, at full size (the paper's) and in quick mode (for tests).

The numbers that come from the paper are quoted with their place in it; everything else is a
size of the computation (grid points, realisations), not a physical constant.
"""

from __future__ import annotations

from dataclasses import dataclass

from jaxtiming.errors import JaxtimingError

__all__ = ["PaperConfig", "VLBI_PARALLAX", "PUBLISHED_LIMITS", "PULSARS", "ROBUSTNESS_GRID", "ECLIPTIC_LATITUDE_PAPER",
           "INSTRUMENTS", "JUMP_STRUCTURES", "JUMP_EVIDENCE_ROWS"]

PULSARS = ("J0437-4715", "J1713+0747")

#: VLBI parallaxes [mas] of Sect. 4.3: (value, upper error, lower error); J0437-4715 from
#: Deller et al. 2008 (LBA), J1713+0747 from Chatterjee et al. 2009 (VLBA).
VLBI_PARALLAX = {"J0437-4715": (6.396, 0.054, 0.054), "J1713+0747": (0.95, 0.06, 0.05)}

#: Table 3 (units of 1e-13 in the paper; plain amplitudes here).  Only the power law and the
#: models whose (f0, gamma) are known can be recomputed; the others are quoted for reference.
PUBLISHED_LIMITS = {
    "powerlaw": {"J0437-4715": 0.91e-13, "J1713+0747": 1.3e-13},
    "VHM": {"J0437-4715": 0.91e-13, "J1713+0747": 1.3e-13},
    "BVRhf": {"J0437-4715": 0.91e-13, "J1713+0747": 1.2e-13},
    "VHMhopk": {"J0437-4715": 0.92e-13, "J1713+0747": 1.2e-13},
    "KBD": {"J0437-4715": 0.91e-13, "J1713+0747": 1.3e-13},
}

#: Ecliptic latitudes the paper quotes in Sect. 4.2 [deg] (ours come from astropy).
ECLIPTIC_LATITUDE_PAPER = {"J0437-4715": -67.87, "J1713+0747": 30.87}

#: Robustness grid of broken power laws (a grid of shapes, not models): the break frequency f0
#: [Hz] and the high-frequency index gamma of h_c = h0 (f/f0)^alpha (1 + f/f0)^gamma above
#: fc = 1e-8 Hz, spanning an order of magnitude around the one known fit (svc08: f0 = 3.72e-8,
#: gamma = -1.08) and a shallow to a steep turnover.
ROBUSTNESS_GRID = {"f0": (1e-8, 1e-7), "gamma": (-0.5, -2.0)}


#: The instrument (backend) behind each backend-group name of the public sets' ``-f`` flags,
#: ``RECEIVER_BACKEND``: H-OH and MULTI are Parkes' two 20-cm receivers, 10CM/50CM the 10/50-cm
#: receiver; a trailing ``m``/``n`` is one of CPSR2's two simultaneous 64-MHz bands (1341 and
#: 1405 MHz), a trailing ``1``/``2`` one of the two bands of FPTM, S2 and CPSR.  Neither paper
#: nor its sources (Verbiest et al. 2008, 2009) list the JUMPs they fitted: the report infers
#: the structure from the published table (:data:`JUMP_STRUCTURES`); these names only regroup the groups.
INSTRUMENTS = {"fptm": "FPTM", "fptm1": "FPTM", "s21": "S2", "s22": "S2", "cpsr1": "CPSR",
               "cpsr11": "CPSR", "cpsr12": "CPSR", "cpsr2m": "CPSR2", "cpsr2n": "CPSR2",
               "CPSR2m": "CPSR2", "CPSR2n": "CPSR2", "CPSR2": "CPSR2", "AFB": "AFB",
               "WBCORR": "WBCORR", "PDFB1": "PDFB1", "PDFB2": "PDFB2", "PDFB3": "PDFB3",
               "PDFB4": "PDFB4", "APSR": "APSR"}


def _receiver_backend(group):
    rx, _, be = str(group).partition("_")
    if be not in INSTRUMENTS:
        raise JaxtimingError(f"backend group {group!r}: instrument unknown (expected RECEIVER_BACKEND "
                             f"with BACKEND one of {', '.join(sorted(INSTRUMENTS))})")
    return rx, INSTRUMENTS[be]


#: The JUMP structures considered for the paper's fit (neither the paper nor its sources list the
#: JUMPs they fitted): the label every ``-f`` group's JUMP is merged into, or None for no fitted
#: JUMP.  One per ``-f`` group is how a data set is loaded (as the IPTA DR2 par file of
#: J0437-4715 has it).  Which one a run fits is inferred from the published table
#: (:func:`jaxtiming.paper.compute.infer_jump_structure`) unless ``PaperConfig.jumps`` names one;
#: the others are switches of the report.
def _group(group):
    return group


def _instrument(group):
    return _receiver_backend(group)[1]


def _band_instrument(group):
    rx, inst = _receiver_backend(group)
    return f"{'20CM' if rx in ('H-OH', 'MULTI') else rx}_{inst}"


def _receiver_instrument(group):
    return "_".join(_receiver_backend(group))


JUMP_STRUCTURES = {"one per -f group": _group, "none": None, "one per instrument": _instrument,
                   "one per instrument and band": _band_instrument,
                   "one per receiver and instrument": _receiver_instrument}

#: Table rows the JUMP structure is inferred from: the binary and DM rows, which the JUMPs move
#: most.  Left out: the astrometric rows (the test of the inference), F0 and F1 (set by the
#: band's low edge, see the band switch) and XDOT (a separate fit).
JUMP_EVIDENCE_ROWS = ("DM", "PB", "PBDOT", "T0", "A1", "OM", "OMDOT", "KOM", "KIN", "M2", "ECC")


@dataclass(frozen=True)
class PaperConfig:
    """Sizes of the reproduction.  ``PaperConfig()`` is the paper's; ``PaperConfig.quick()``
    the reduced one the tests run."""

    grid_amplitudes: tuple = (1e-15, 1e-13, 200)      # Sect. 2.4: 200 log-spaced amplitudes
    realisations: int = 1000                           # per amplitude (Sect. 2.4)
    sources: int = 1000                                # per realisation (Sect. 2.4)
    table_amplitude: float = 1e-14                     # Tables 1 and 2, footnote b
    table_realisations: int = 1000
    limit_amplitudes: tuple = (1e-14, 1e-12, 81)       # Table 3 search, extended to 1e-12
    limit_realisations: int = 1000
    band_amplitudes: tuple = (1e-15, 1e-13, 41)        # Figure 7 (normal and ultralow bands)
    band_realisations: int = 1000
    leakage_amplitude: float = 5e-13                   # Sect. 4.1's narrow-band runs
    leakage_realisations: int = 1000
    wrap_amplitudes: tuple = (1e-14, 3e-14, 1e-13)     # ultralow amplitudes for phase wrapping
    wrap_realisations: int = 100
    seed: int = 0
    generator: str = "planewave"
    band: tuple = (1e-9, 1e-7)                         # the "normal" band (Figure 7 caption)
    quick_mode: bool = False
    jumps: str = "infer"                               # a JUMP_STRUCTURES label, or inferred
    # the same random numbers at every amplitude of a sweep (SweepConfig.common_random); default,
    # as the paper: independent realisations per amplitude
    common_random: bool = False

    @classmethod
    def quick(cls, seed: int = 0, jumps: str = "infer", common_random: bool = False) -> PaperConfig:
        return cls(grid_amplitudes=(1e-15, 1e-13, 8), realisations=100, sources=300,
                   table_realisations=200, limit_amplitudes=(1e-14, 1e-12, 9), limit_realisations=100,
                   band_amplitudes=(1e-15, 1e-13, 5), band_realisations=100,
                   leakage_realisations=100, wrap_amplitudes=(3e-14, 1e-13), wrap_realisations=8,
                   seed=seed, quick_mode=True, jumps=jumps, common_random=common_random)

    def validate(self) -> None:
        if self.jumps != "infer" and self.jumps not in JUMP_STRUCTURES:
            raise JaxtimingError(f"paper config: jumps must be 'infer' or one of "
                                 f"{', '.join(repr(k) for k in JUMP_STRUCTURES)}, not {self.jumps!r}")
        for name in ("realisations", "sources", "table_realisations", "limit_realisations",
                     "band_realisations", "leakage_realisations", "wrap_realisations"):
            if getattr(self, name) < 2:
                raise JaxtimingError(f"paper config: {name} must be at least 2")
        for name in ("grid_amplitudes", "limit_amplitudes", "band_amplitudes"):
            lo, hi, n = getattr(self, name)
            if not (0 < lo < hi) or n < 2:
                raise JaxtimingError(f"paper config: {name} must be (lo, hi, n) with 0 < lo < hi, n >= 2")
