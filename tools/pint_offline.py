"""Set PINT 1.1.8 up to run without network (recipe of shared/reference/pint-offline.md).

Import this module before anything else from PINT; :func:`setup` registers the local clock
files and the DE421 kernel.  Used by the reference makers and comparison scripts in tools/.
"""

import json
import os

CLOCK_DIR = "/work/shared/data/clock"


def setup(clock_dir=CLOCK_DIR):
    """Configure astropy/PINT for offline use; return the path of de421.bsp."""
    import astropy
    from astropy.utils import iers

    iers.conf.auto_download = False
    iers.conf.auto_max_age = None
    astropy.utils.data.conf.allow_internet = False
    import skyfield_data

    de421 = os.path.join(os.path.dirname(skyfield_data.__file__), "data", "de421.bsp")
    import pint
    import pint.observatory as pobs
    import pint.solar_system_ephemerides as sse
    from pint.observatory.clock_file import ClockFile
    from pint.observatory.topo_obs import TopoObs

    sse.load_kernel("de421", path=de421)
    for y in [2013] + list(range(2015, 2026)):
        v = f"bipm{y}"
        f = f"{clock_dir}/tai2tt_{v}.clk"
        if os.path.exists(f):
            pobs._bipm_clock_versions[v] = ClockFile.read(f, format="tempo2",
                                                          bogus_last_correction=(v <= "bipm2019"))
    pobs._gps_clock = ClockFile.read(f"{clock_dir}/gps2utc.clk", format="tempo2")
    obs = json.load(open(os.path.join(os.path.dirname(pint.__file__), "data/runtime/observatories.json")))
    for name, clk in (("arecibo", "ao2gps.clk"), ("gbt", "gbt2gps.clk"), ("parkes", "pks2gps.clk")):
        o = obs[name]
        TopoObs(name, tempo_code=o.get("tempo_code"), itoa_code=o.get("itoa_code"),
                aliases=o.get("aliases"), itrf_xyz=o["itrf_xyz"], clock_file=clk, clock_fmt="tempo2",
                clock_dir=clock_dir, apply_gps2utc=True, overwrite=True, origin="local tempo2 clock file")
    return de421
