"""Physical constants and unit conversions (SI unless stated).

Values follow astropy/IAU 2015 nominal values where a choice exists, so that comparisons
with PINT (which uses astropy constants) are like for like.
"""

import math

__all__ = [
    "C", "AU_M", "AU_LS", "DAY_S", "YEAR_S", "JULIAN_YEAR_D", "T_SUN_S", "DM_CONST",
    "MAS_RAD", "DEG_RAD", "HOUR_RAD", "ARCSEC_RAD", "KPC_M", "F_YR",
]

C = 299792458.0                       # speed of light [m/s]
AU_M = 149597870700.0                 # astronomical unit [m] (IAU 2012, exact)
AU_LS = AU_M / C                      # AU in light-seconds
DAY_S = 86400.0                       # day [s]
JULIAN_YEAR_D = 365.25                # Julian year [day]
YEAR_S = JULIAN_YEAR_D * DAY_S        # Julian year [s]
F_YR = 1.0 / YEAR_S                   # 1/yr [Hz], the GWB reference frequency
GM_SUN = 1.3271244e20               # IAU 2015 nominal solar mass parameter [m^3/s^2] (astropy GM_sun)
T_SUN_S = GM_SUN / C**3               # GM_sun/c^3 [s]
DM_CONST = 1.0 / 2.41e-4              # dispersion constant [MHz^2 s cm^3 / pc] (tempo/PINT convention)
DEG_RAD = math.pi / 180.0             # degree [rad]
HOUR_RAD = math.pi / 12.0             # hour angle [rad]
ARCSEC_RAD = DEG_RAD / 3600.0         # arcsecond [rad]
MAS_RAD = ARCSEC_RAD / 1000.0         # milliarcsecond [rad]
PC_M = 3.0856775814913673e16          # parsec [m]
KPC_M = 1e3 * PC_M                    # kiloparsec [m]
