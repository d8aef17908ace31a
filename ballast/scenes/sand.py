"""Sand penetration: fine particles rained onto a ballast bed and worked in by vibration, and
the fouling indices (docs/scenes.md).

Indices (as tabulated by Rojas-Vivanco et al. 2025, *Transp. Geotech.* 55:101701):

* Fouling Index (Selig & Waters 1994): ``FI = P4.75 + P0.075`` [%], percent by mass passing the
  4.75 mm and 75 um sieves; classes clean 0-1, moderately clean 1-10, moderately fouled 10-20,
  fouled 20-40, highly fouled > 40.
* Void Contaminant Index (Tennakoon et al. 2012, *Geotech. Test. J.* 35(4):629-640):
  ``VCI = (1 + e_f)/e_b * (Gs_b/Gs_f) * (M_f/M_b) * 100`` [%], e void ratios of the fouling
  material (f) and of the ballast (b), Gs specific gravities, M dry masses.

Explicit sand: real wind-blown sand (0.075-2 mm) against 40 mm ballast is a size ratio of 20 to
500, beyond what a box of a few hundred stones can carry. The scene therefore uses
*coarse-grained* sand: each DEM sand sphere of diameter ``d50_ballast / size_ratio`` (ratio
<= 50, default 8) stands for many real grains; its mass is what counts in VCI, and FI is
computed for the real sand it represents (all passing 4.75 mm, ``p0075`` percent passing
75 um). Implicit fouling (`implicit_friction`, `implicit_material`, ``vci_series(...,
fouling="implicit")``) instead lowers the ballast friction (and rolling friction) with VCI,
as Wang, Meguid & Mitri (2021) do, scaled so that tan(phi) falls from 64.5 deg (clean) to
53.4 deg at VCI 40 % (Sweta & Hussaini, IIT Patna, direct shear on soil-fouled ballast):
the model for sand finer than the bed can resolve. On the test bed it gives the fouled bed
more settlement (tests/test_scenes_trends.py); the explicit 13 mm sand props the stones.

Example
-------
>>> from ballast.scenes.sand import fouling_index, fouling_class, vci
>>> fouling_index(18.48, 7.0)          # the worked example of Rojas-Vivanco et al. 2025
25.48
>>> fouling_class(25.48)
'fouled'
>>> round(vci(e_f=0.7, e_b=0.75, gs_b=2.7, gs_f=2.65, m_f=10.0, m_b=100.0), 2)
23.09
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..scene import STANDARD_GRAVITY

#: largest stone/sand size ratio of `rain_sand` (see there)
MAX_SIZE_RATIO = 50.0

FI_CLASSES = ((1.0, "clean"), (10.0, "moderately clean"), (20.0, "moderately fouled"),
              (40.0, "fouled"), (math.inf, "highly fouled"))


def fouling_index(p475, p0075):
    """Selig & Waters FI [%] from percent passing 4.75 mm and 75 um."""
    for v, n in ((p475, "p475"), (p0075, "p0075")):
        if not (0 <= v <= 100):
            raise InputError(f"expected a percentage in [0, 100], got {v!r}", None, None, n)
    if p0075 > p475:
        raise InputError("percent passing 75 um cannot exceed percent passing 4.75 mm", None,
                         None, "p0075")
    return round(float(p475) + float(p0075), 10)


def fouling_class(fi):
    """Selig & Waters class of a fouling index [%]."""
    for lim, name in FI_CLASSES:
        if fi <= lim:
            return name


def vci(e_f, e_b, gs_b, gs_f, m_f, m_b):
    """Void Contaminant Index [%] (Tennakoon et al. 2012)."""
    if not (e_b > 0 and m_b > 0 and gs_f > 0):
        raise InputError("VCI needs e_b > 0, m_b > 0 and gs_f > 0", None, None, "vci")
    return (1.0 + e_f) / e_b * (gs_b / gs_f) * (m_f / m_b) * 100.0


def fouling_mass(target_vci, e_f, e_b, gs_b, gs_f, m_b):
    """Mass of fouling material [kg] that gives ``target_vci`` [%] (VCI solved for M_f)."""
    return target_vci / 100.0 * e_b / (1.0 + e_f) * (gs_f / gs_b) * m_b


def fi_of_mix(m_ballast, m_sand, p0075_sand=0.0):
    """FI [%] of ballast (all retained on 4.75 mm) mixed with sand (all passing 4.75 mm, of
    which ``p0075_sand`` percent passes 75 um)."""
    tot = m_ballast + m_sand
    p475 = 100.0 * m_sand / tot
    return fouling_index(p475, p475 * p0075_sand / 100.0)


def implicit_friction(mu_clean, vci_percent, phi_clean=64.5, phi_40=53.4):
    """Ballast friction coefficient for a bed fouled to ``vci_percent`` [%] (implicit model):
    ``mu = mu_clean * (1 - (1 - tan(phi_40)/tan(phi_clean)) * VCI/40)``."""
    if not (0 <= vci_percent <= 100):
        raise InputError(f"expected 0 <= VCI <= 100 [%], got {vci_percent!r}", None, None, "vci")
    drop = 1.0 - math.tan(math.radians(phi_40)) / math.tan(math.radians(phi_clean))
    return float(mu_clean) * (1.0 - drop * vci_percent / 40.0)


def implicit_material(material, vci_percent, rolling=True, phi_clean=64.5, phi_40=53.4):
    """The ballast ``material`` (a dict of `Scene.add_material` keywords) of a bed fouled to
    ``vci_percent`` [%] in the implicit model: ``friction`` scaled as `implicit_friction`
    and, with ``rolling`` (default), ``rolling_friction`` by the same factor.

    Why both: Sweta & Hussaini's loss (64.5 to 53.4 deg at VCI 40) is that of the assembly's
    friction angle, and in a sphere bed the rolling resistance (the surrogate of shape:
    Irazabal 2017, PhD thesis, UPC/CIMNE) carries a large part of that angle; fines at the
    contacts fill the asperities it stands for. Scaling the sliding friction alone leaves the rolling resistance of a clean bed, and
    on the test bed of tests/test_scenes_trends.py that fouled bed settled less than the
    clean one on one seed of five (docs/scenes.md, Measured trends). One factor for both is
    the simplest map [E]; calibrating phi(mu, mu_r) of the DEM bed against the direct shear
    angles is not done.
    """
    if "friction" not in material:
        raise InputError("implicit fouling needs the ballast material's friction", None, None,
                         "friction")
    out = dict(material)
    f = implicit_friction(1.0, vci_percent, phi_clean, phi_40)
    out["friction"] = float(material["friction"]) * f
    if rolling and material.get("rolling_friction"):
        out["rolling_friction"] = float(material["rolling_friction"]) * f
    return out


def rain_sand(specimen, material, wall_material, sand_material, target_vci=25.0, size_ratio=8.0,
              e_f=0.7, gs_f=2.65, p0075=0.0, cc=0.2, vibration=(0.001, 30.0), vibrate_time=0.3,
              local_damping=0.1, dt_factor=0.2, sweep=False, hold_stones=False, seed=1,
              progress=False):
    """Rain coarse-grained sand onto a packed ``specimen`` and vibrate it into the voids.

    The sand mass comes from ``target_vci`` [%] (VCI solved for M_f with the bed's void ratio
    e_b = n/(1-n) from ``specimen.porosity``, sand void ratio ``e_f``, specific gravities
    ``material["density"] / 1000`` for the ballast and ``gs_f`` for the sand). The sand spheres
    (diameter d50/size_ratio) are placed at concentration ``cc`` in a layer above the bed, then
    the floor vibrates vertically with ``vibration`` = (amplitude [m], frequency [Hz]) for
    ``vibrate_time`` [s] and the bed comes to rest. ``target_vci = 0`` places no sand and
    vibrates the bed all the same: the clean control of a fouled series (vibration alone
    compacts the bed, so an unvibrated clean bed is not the same test). ``sweep``: remove the
    sand whose centre stayed above the bed depth (the surface is levelled before a sleeper
    goes on; ``n_swept`` counts it, ``vci`` is then that of the sand left). ``hold_stones``:
    the stones are fixed while the sand goes in, so the fouled bed keeps the clean bed's
    skeleton (VCI 0 then returns the bed unchanged).

    Returns dict: ``specimen`` (the fouled `Specimen`, ``is_sand`` marking the sand; None for
    no sand), centers, radii, is_sand (bool), n_sand, n_swept, sand_diameter [m], ``vci`` [%] (from the
    sand mass placed), ``vci_in_bed`` [%] (from the sand whose centre ended below the bed
    depth), ``fi`` [%] and ``fi_class`` of the mix for real sand with ``p0075`` percent
    passing 75 um (all sand passes 4.75 mm, all ballast is retained), ``fraction_in_bed``
    (fraction of the sand below the bed depth; nan without sand) and ``e_b``.
    """
    import ballast
    from .regions import Box
    from .specimen import Specimen, place, stable_dt
    # the multi-level neighbour grid keeps the search cost per contact that of a monodisperse
    # bed at any ratio (tested against brute force up to 50: tests/test_neighbor_multilevel.py);
    # what grows is the sand count, as size_ratio**3 at a given VCI, and the time step
    if not (1 < size_ratio <= MAX_SIZE_RATIO):
        raise InputError(f"expected a size ratio in (1, {MAX_SIZE_RATIO}], got {size_ratio!r}",
                         None, None, "size_ratio")
    e_b, m_b, m_f = _fouling_target(specimen, material, target_vci, e_f, gs_f)
    if not (0 <= p0075 <= 100):
        raise InputError(f"expected p0075 in [0, 100] [%], got {p0075!r}", None, None, "p0075")
    rng = np.random.default_rng(seed)
    box = specimen.region
    lo, hi = box.bounds
    rho_b, rho_f = material["density"], sand_material["density"]
    ds = specimen.d50 / size_ratio
    ns = int(round(m_f / (rho_f * math.pi / 6 * ds ** 3)))
    if target_vci > 0:
        ns = max(ns, 1)
    top = float(np.max(specimen.centers[:, 2] + specimen.radii))
    if ns:
        layer = Box((lo[0], lo[1], top + ds), (hi[0], hi[1], top + 2 * ds))
        xs = place(layer, np.full(ns, ds), cc, rng, pattern=1)
    else:
        xs = np.zeros((0, 3))
    sc = ballast.Scene(gravity=STANDARD_GRAVITY)
    sc.add_material("ballast", **material)
    sc.add_material("wall", **wall_material)
    sc.add_material("sand", **sand_material)
    amp, freq = vibration
    z_top = float(xs[:, 2].max()) + ds if ns else top + 2 * ds
    full = box.with_top(z_top)
    for name, p, nrm in (("floor", lo, (0, 0, 1)), ("wall_x0", lo, (1, 0, 0)),
                         ("wall_x1", full.hi, (-1, 0, 0)), ("wall_y0", lo, (0, 1, 0)),
                         ("wall_y1", full.hi, (0, -1, 0))):
        motion = ballast.scene.Sinusoid((0, 0, amp), freq) if name == "floor" else None
        sc.add_plane(point=p, normal=nrm, material="wall", name=name, motion=motion)
    nb = specimen.n
    # hold_stones: the stones stay where they are (fixed) while the sand finds its way in,
    # so a fouled bed and its clean control have the very same skeleton
    sc.add_spheres(specimen.centers, specimen.radii, "ballast", fixed=bool(hold_stones))
    if ns:
        sc.add_spheres(xs, 0.5 * ds, "sand")
    if hold_stones and not ns:
        # nothing moves: the clean control is the bed itself
        x, r = specimen.centers.copy(), specimen.radii.copy()
    else:
        sim = ballast.Simulation(sc, seed=seed, dt=stable_dt(None, sc, dt_factor),
                                 local_damping=local_damping, progress=progress)
        sim.run(time=vibrate_time)
        sim.set_wall_velocity("floor", (0, 0, 0))
        fall = math.sqrt(2 * (z_top - lo[2]) / -sc.gravity[2])
        sim.run(time=max(0.1, 0.5 * fall))
        x = np.array(sim.spheres.position)
        r = np.array(sim.spheres.radius)
    is_sand = np.arange(len(r)) >= nb
    n_swept = 0
    if sweep and ns:
        # sand left on the surface is swept off, as the surface of a fouled box is levelled
        # before the sleeper goes on: a sleeper seated on a loose sand sphere would count
        # squeezing it as settlement of the bed
        keep = ~is_sand | (x[:, 2] < lo[2] + specimen.bed_depth)
        n_swept = int(np.count_nonzero(~keep))
        x, r, is_sand = x[keep], r[keep], is_sand[keep]
        ns -= n_swept
    m1 = rho_f * 4 / 3 * math.pi * r ** 3
    m_f_placed = float(np.sum(m1[is_sand]))
    below = x[:, 2] < lo[2] + specimen.bed_depth
    m_f_in = float(np.sum(m1[is_sand & below]))
    inside = float(np.mean(below[is_sand])) if ns else float("nan")
    fouled = Specimen(x, r, box, specimen.bed_depth, specimen.porosity,
                      dict(specimen.meta, target_vci=target_vci, size_ratio=size_ratio,
                           vibration=list(vibration), vibrate_time=vibrate_time),
                      is_sand=is_sand if ns else None)
    fi = fi_of_mix(m_b, m_f_placed, p0075)
    return dict(specimen=fouled, centers=x, radii=r, is_sand=is_sand, n_sand=int(ns),
                n_swept=n_swept,
                sand_diameter=ds,
                vci=vci(e_f, e_b, rho_b / 1000, gs_f, m_f_placed, m_b),
                vci_in_bed=vci(e_f, e_b, rho_b / 1000, gs_f, m_f_in, m_b),
                fi=fi, fi_class=fouling_class(fi), fraction_in_bed=inside, e_b=e_b)


def vci_series(specimen, material, wall_material, sand_material, program,
               vci_levels=(0.0, 10.0, 25.0, 40.0), output="sand.h5", cycles=4, seed=1,
               sand=None, test=None, fouling="explicit", progress=False):
    """The same cyclic sleeper test on beds fouled to several VCI, all from one clean bed.

    ``fouling = "explicit"`` (default): for each level v [%] of ``vci_levels``, `rain_sand` on
    ``specimen`` with ``target_vci = v`` and the keyword arguments ``sand`` (v = 0: the same
    vibration, no sand), then `ballast.scenes.cyclic_box.build` with ``program``, ``cycles`` and
    the keyword arguments ``test``, run to ``<output stem>_vciNN.h5``. Every bed gets the same
    seed, the same vibration and the same load; only the sand differs.

    ``fouling = "implicit"``: no sand spheres; every level runs the same test on ``specimen``
    itself (the very same packing, not vibrated) with the ballast material of
    `implicit_material` at VCI v (friction and rolling friction lowered), for sand finer than
    the bed can resolve. ``sand_material`` may be None; ``sand`` may hold ``e_f``, ``gs_f``,
    ``p0075`` (the sand the VCI stands for: its mass gives FI) and ``rolling`` (bool, see
    `implicit_material`).

    Returns a list of dicts, one per level: ``vci_target``, ``vci``, ``vci_in_bed``, ``fi``,
    ``fi_class``, ``n_sand``, ``fraction_in_bed`` (see `rain_sand`; implicit: vci and
    vci_in_bed are the target, n_sand 0, fraction_in_bed nan), ``friction`` and
    ``rolling_friction`` of the ballast in the test, and ``path``, the run file. The
    settlement of each level comes from that file (`analysis.settlement.cycles`: ``permanent``
    from the seated sleeper at t0, ``settlement_total`` from first contact,
    ``settlement_stones`` from the top of the stones under the sleeper); this solver module
    computes none of it.
    """
    import os
    from . import cyclic_box as cb
    sand = dict(sand or {})
    test = dict(test or {})
    levels = [float(v) for v in vci_levels]
    if not levels:
        raise InputError("vci_series needs at least one VCI level", None, None, "vci")
    if fouling not in ("explicit", "implicit"):
        raise InputError(f"unknown fouling model {fouling!r} (expected explicit or implicit)",
                         None, None, "fouling")
    if fouling == "implicit":
        extra = set(sand) - {"e_f", "gs_f", "p0075", "rolling"}
        if extra:
            # rain settings would be silently ignored: no sand is rained in this model
            raise InputError(f"implicit fouling takes no sand settings {sorted(extra)} "
                             "(only e_f, gs_f, p0075, rolling)", None, None, "sand")
        if specimen.is_sand is not None:
            raise InputError("implicit fouling starts from a clean bed (this one has sand)",
                             None, None, "sand")
    elif sand_material is None:
        raise InputError("explicit fouling needs sand_material", None, None, "sand")
    stem = os.path.splitext(output)[0]
    out = []
    for v in levels:
        if fouling == "explicit":
            rs = rain_sand(specimen, material, wall_material, sand_material, target_vci=v,
                           seed=seed, progress=progress, **sand)
            bed, mat = rs["specimen"], material
        else:
            rs = _implicit_indices(specimen, material, v, **{k: sand[k] for k in sand
                                                             if k != "rolling"})
            bed = specimen
            mat = implicit_material(material, v, rolling=sand.get("rolling", True))
        box = cb.build(bed, mat, wall_material, program, cycles=cycles,
                       seed=seed, sand_material=sand_material, progress=progress, **test)
        box.info.update(vci_target=v, vci=rs["vci"], vci_in_bed=rs["vci_in_bed"], fi=rs["fi"],
                        n_sand=rs["n_sand"], fouling=fouling, friction=mat.get("friction"),
                        rolling_friction=mat.get("rolling_friction"))
        path = f"{stem}_vci{int(round(v)):02d}.h5"
        box.run(path, progress=progress)
        out.append(dict({k: rs[k] for k in ("vci", "vci_in_bed", "fi", "fi_class", "n_sand",
                                            "fraction_in_bed")},
                        vci_target=v, path=path, friction=mat.get("friction"),
                        rolling_friction=mat.get("rolling_friction")))
    return out


def _implicit_indices(specimen, material, target_vci, e_f=0.7, gs_f=2.65, p0075=0.0):
    """VCI and FI of a bed fouled implicitly to ``target_vci`` [%]: FI of the sand mass that
    VCI stands for (`fouling_mass` with the bed's e_b), as `rain_sand` reports them."""
    e_b, m_b, m_f = _fouling_target(specimen, material, target_vci, e_f, gs_f)
    fi = fi_of_mix(m_b, m_f, p0075)
    return dict(vci=float(target_vci), vci_in_bed=float(target_vci), fi=fi,
                fi_class=fouling_class(fi), n_sand=0, fraction_in_bed=float("nan"), e_b=e_b)


def _fouling_target(specimen, material, target_vci, e_f, gs_f):
    """The bed's void ratio e_b, its ballast mass m_b [kg] and the sand mass m_f [kg] that
    fouls it to ``target_vci`` [%] (`fouling_mass`, ballast specific gravity from its
    density)."""
    if not (0 <= target_vci <= 100):
        raise InputError(f"expected a target VCI in [0, 100] [%], got {target_vci!r}", None,
                         None, "vci")
    n_b = specimen.porosity
    e_b = n_b / (1 - n_b)
    rho_b = material["density"]
    m_b = float(np.sum(rho_b * 4 / 3 * math.pi * specimen.radii ** 3))
    return e_b, m_b, fouling_mass(target_vci, e_f, e_b, rho_b / 1000, gs_f, m_b)
