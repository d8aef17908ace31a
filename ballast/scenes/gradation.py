"""Ballast gradations (percent passing by mass) and sampling particle sizes from them.

Tables (sieve [mm] -> (lower, upper) percent passing) of the standards below (docs/scenes.md);
the tags say how the numbers were obtained: [V] read in the source, [S] read only in a
secondary source, [R] recalled from the literature, not re-read:

* ``tbt2140_special``: China TB/T 2140-2008 special grade 22.4-63 mm, square-hole sieves [S]
  (two secondary pages that agree digit for digit; the standard itself was not reached).
* ``tbt2140_first_new``: TB/T 2140-2008 first grade, new lines, 16-63 mm [S].
* ``en13450_A``: EN 13450 31.5/50 category A [R] (recalled; identical to the TB/T special grade).
* ``arema_4``: AREMA Manual for Railway Engineering ch. 1 part 2, No. 4 (1.5"-3/4") [V]
  (Graniterock data sheet), with No. 8 (2.36 mm) at 0 %.
* ``uow_triaxial``: the UOW large cyclic triaxial specimens (Sun, Indraratna & Nimbalkar 2016,
  *J. Geotech. Geoenviron. Eng.* 142(1): d_min 19, d_max 53 mm, d50 37.5 mm, Cu 1.5 [R]).

Sizes are sampled from the **mid-band curve** (the mean of lower and upper limits), interpolated
linearly in log(sieve size); below the smallest listed sieve the curve falls to 0 % at the
table's ``floor`` sieve, and it is 100 % at the first sieve whose both limits are 100. The
sampling makes the *mass* fractions follow the curve: the number density of diameters is the
mass density divided by d^3.

Legacy sizes (``IPATTERN``, ``DMAX/D``, ``DMIN/D``, ``D``): the manual only says "size
distribution mode", so we define IPATTERN 0 = all diameters D; 1 = diameters uniform in number
between DMIN/D*D and DMAX/D*D; 2 = uniform in mass over that range (equal mass per diameter
interval), see `legacy_diameters`.

Example
-------
>>> import numpy as np
>>> from ballast.scenes.gradation import GRADATIONS, sample_diameters, passing
>>> g = GRADATIONS["tbt2140_special"]
>>> round(g.mid_passing(40.0), 1)
47.5
>>> d = sample_diameters(g, 4000, np.random.default_rng(1))
>>> bool(abs(passing(d, 40.0) - 47.5) < 3)
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Gradation:
    """A gradation envelope: ``sieves`` [mm] ascending, ``lower`` and ``upper`` percent
    passing, ``floor`` [mm] where the curve reaches 0 %, and its ``source``."""

    name: str
    sieves: tuple
    lower: tuple
    upper: tuple
    floor: float
    source: str

    @property
    def mid(self):
        return 0.5 * (np.asarray(self.lower, float) + np.asarray(self.upper, float))

    def curve(self):
        """(sizes [mm], percent passing) of the mid-band curve, from 0 % to 100 %."""
        s = np.asarray(self.sieves, float)
        p = self.mid
        top = int(np.flatnonzero(p >= 100.0)[0])
        s, p = s[:top + 1], p[:top + 1]
        if p[0] > 0:
            s, p = np.r_[self.floor, s], np.r_[0.0, p]
        return s, p

    def mid_passing(self, size_mm):
        """Mid-band percent passing at ``size_mm`` [mm] (log-linear interpolation)."""
        s, p = self.curve()
        return float(np.interp(math.log(size_mm), np.log(s), p))

    def characteristic(self, percent):
        """Size [mm] at which ``percent`` passes on the mid-band curve (d10, d50 ...)."""
        s, p = self.curve()
        return float(math.exp(np.interp(percent, p, np.log(s))))


GRADATIONS = {
    "tbt2140_special": Gradation(
        "tbt2140_special", (22.4, 31.5, 40, 50, 63), (0, 1, 30, 70, 100), (3, 25, 65, 99, 100),
        16.0, "TB/T 2140-2008 special grade [S]"),
    "tbt2140_first_new": Gradation(
        "tbt2140_first_new", (16, 25, 35.5, 45, 56, 63), (0, 5, 25, 55, 92, 100),
        (5, 15, 40, 75, 97, 100), 11.2, "TB/T 2140-2008 first grade, new lines [S]"),
    "en13450_A": Gradation(
        "en13450_A", (22.4, 31.5, 40, 50, 63), (0, 1, 30, 70, 100), (3, 25, 65, 99, 100), 16.0,
        "EN 13450 31.5/50 category A [R]"),
    "arema_4": Gradation(
        "arema_4", (2.36, 9.5, 19.05, 25.4, 38.1, 50.8), (0, 0, 0, 20, 90, 100),
        (0, 5, 15, 55, 100, 100), 2.36, "AREMA No. 4, Graniterock data sheet [V]"),
    # the UOW cyclic triaxial specimens (Sun, Indraratna & Nimbalkar 2016: d_max 53, d_min 19
    # mm, d50 35-40 mm, Cu 1.5-1.6 [R]); one curve through those points (d10 26.5, d50 37.5,
    # d60 40.2 mm, Cu 1.52), lower = upper
    "uow_triaxial": Gradation(
        "uow_triaxial", (19.0, 26.5, 37.5, 53.0), (0, 10, 50, 100), (0, 10, 50, 100), 19.0,
        "UOW large triaxial specimens, latite basalt (Sun et al. 2016) [R]"),
}


def get_gradation(name):
    """A `Gradation` by name (keys of `GRADATIONS`), or an `InputError` listing them."""
    if isinstance(name, Gradation):
        return name
    try:
        return GRADATIONS[name]
    except KeyError:
        raise InputError(f"unknown gradation {name!r} (expected one of "
                         f"{', '.join(GRADATIONS)})", None, None, "gradation") from None


def sample_diameters(gradation, n, rng, scale=1.0):
    """``n`` diameters [m] whose mass fractions follow the mid-band curve of ``gradation``.

    ``scale`` multiplies every size (a scaled-down box keeps the curve's shape). Sizes in the
    table are in mm; the result is in m.
    """
    g = get_gradation(gradation)
    if int(n) != n or n < 1:
        raise InputError(f"expected a positive number of particles, got {n!r}", None, None, "n")
    s, p = g.curve()
    # fine grid in log d; mass density per unit log d is piecewise constant between sieves
    u = np.linspace(math.log(s[0]), math.log(s[-1]), 4001)
    mass_cdf = np.interp(u, np.log(s), p) / 100.0
    dm = np.diff(mass_cdf)
    um = 0.5 * (u[1:] + u[:-1])
    dn = dm * np.exp(-3.0 * um)          # number ~ mass / d^3
    cdf = np.r_[0.0, np.cumsum(dn)]
    cdf /= cdf[-1]
    q = rng.random(int(n))
    logd = np.interp(q, cdf, u)
    return np.exp(logd) * 1e-3 * float(scale)


def passing(diameters, size_mm, scale=1.0):
    """Percent by mass of ``diameters`` [m] smaller than the sieve ``size_mm`` [mm] * scale."""
    d = np.asarray(diameters, float)
    m = d ** 3
    return float(100.0 * m[d < size_mm * 1e-3 * scale].sum() / m.sum())


def passing_standard_error(diameters, size_mm, scale=1.0):
    """Sampling standard error [percentage points] of `passing` for a random sample
    (delta method for a ratio of means: se = sd(m (1[d < s] - F)) / (mean(m) sqrt(N)))."""
    d = np.asarray(diameters, float)
    m = d ** 3
    F = passing(d, size_mm, scale) / 100.0
    z = m * ((d < size_mm * 1e-3 * scale) - F)
    return float(100.0 * z.std(ddof=1) / (m.mean() * math.sqrt(len(d))))


def legacy_diameters(ipattern, D, dmax_d, dmin_d, n, rng):
    """Diameters [m] from the legacy keys: IPATTERN 0 mono-size D; 1 uniform in number on
    [DMIN/D, DMAX/D]*D; 2 equal mass per diameter interval on the same range."""
    D = float(D)
    if not (D > 0):
        raise InputError(f"expected D > 0 [m], got {D!r}", None, None, "D")
    if ipattern == 0:
        return np.full(int(n), D)
    lo, hi = float(dmin_d) * D, float(dmax_d) * D
    if not (0 < lo <= hi):
        raise InputError(f"expected 0 < DMIN/D <= DMAX/D, got {dmin_d!r}, {dmax_d!r}", None, None,
                         "DMIN/D")
    if ipattern == 1:
        return lo + (hi - lo) * rng.random(int(n))
    if ipattern == 2:
        # number density ~ d^-3 on [lo, hi]: inverse CDF of d^-3 is (lo^-2 - q (lo^-2 - hi^-2))^-1/2
        q = rng.random(int(n))
        return (lo ** -2 - q * (lo ** -2 - hi ** -2)) ** -0.5
    raise InputError(f"IPATTERN {ipattern!r} is not defined (expected 0 mono-size, 1 uniform in "
                     "number, 2 uniform in mass)", None, None, "IPATTERN")
