"""A small NANOGrav-style release written for the inject tests: two synthetic pulsars
(:func:`jaxtiming.simulate.synthetic.synthetic_array`, spans 3 and 4 yr, 40-day cadence) as
``PSR.par``, ``PSR.tim`` with ``-f`` backends (``A_1400`` above 1000 MHz, else ``B_820``) and
``PSR_noise.txt`` holding the given text."""

import dataclasses


def write_release(d, noise_txt: str):
    """Write the release into the directory ``d``; returns ``d``."""
    from jaxtiming.io.par import write_par
    from jaxtiming.io.tim import write_tim
    from jaxtiming.simulate.synthetic import synthetic_array

    for p in synthetic_array(2, span_yr=(3.0, 4.0), cadence_days=40.0):
        flags = tuple({**f, "f": "A_1400" if fr > 1000 else "B_820"} for f, fr in zip(p.tim.flags, p.tim.freq_mhz))
        write_par(p.par, d / f"{p.name}.par")
        write_tim(dataclasses.replace(p.tim, flags=flags), d / f"{p.name}.tim")
        (d / f"{p.name}_noise.txt").write_text(noise_txt)
    return d
