"""The time-step rule and the stability limit (docs/core.md "Time-step rule", docs/stability.md).

For every kind of contact the scene can form (sphere-sphere between the materials present, and
sphere-wall for every wall material), evaluated for the stiffest and lightest spheres of each
material, three modes are considered:

* normal: ``omega_n = sqrt(Kn/M)``, contact duration ``T_bc = pi/(omega_n sqrt(1 - zeta^2))``;
* tangential stick (when ``mu > 0``): solid spheres have a tangential effective inverse mass 3.5x
  the normal one, so ``omega_t = sqrt(3.5 Ks/M)`` (1.87 omega_n for ``rns = 1``);
* rolling (when ``mu_r > 0``): ``omega_r = sqrt(kr/Ir)``;
* bonds (docs/bonds.md), four modes per bond: normal ``kn A (1/mi + 1/mj)``, shear
  ``ks A (1/mi + 1/mj + ai^2/Ii + aj^2/Ij)``, bending ``kn I (1/Ii + 1/Ij)`` and twisting
  ``ks J (1/Ii + 1/Ij)`` (contact bonds: ``kn``, ``ks`` [N/m], no moment modes). The rule's
  ``T/50`` uses the stiffest single bond; the stability limit uses the Gershgorin bound
  ``omega^2 <= max over spheres of sum over its bonds k c (1 + [partner free])`` (``c`` the
  inverse mass or inertia term of the sphere), so a sphere with many bonds (an agglomerate)
  lowers dt as it must. Bonds are undamped (zeta = 0); as the bound is rigorous, the rule
  caps dt at ``SAFETY_BONDS = 0.2`` of it (0.1 for contacts).

The rule is ``dt = min over modes of T_mode / (50 icont)`` (``T_mode = pi/omega_d``, the legacy
``icont`` refines it further), capped at 1/10 of the stability limit so that a tiny restitution
(``zeta -> 1``, ``T_bc -> inf``) cannot push it past the limit. The stability limit of velocity
Verlet with the dashpot at the half-step velocity is
``dt_crit = min over modes 2 (sqrt(1 + zeta^2) - zeta)/omega`` (Belytschko et al. 2000).
For the Hertz law the stiffness grows with overlap: it is evaluated at the peak overlap of a
head-on impact at ``impact_velocity`` [m/s], and ``T_bc`` is the Hertz duration
``2.9433 delta_max / v``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .materials import damping_ratio_from_restitution

SAFETY = 0.1          # the rule stays below this fraction of the stability limit
#: for bonds the limit is a rigorous upper bound of the frequency (Gershgorin), so a larger
#: fraction of it is safe: omega_max dt <= 0.4, energy band (omega dt)^2/4 <= 4 %
SAFETY_BONDS = 0.2
STEPS_PER_CONTACT = 50
HERTZ_DURATION = 2.9433


@dataclass
class TimeStepReport:
    """Result of the rule: ``dt`` [s], the stable limit ``dt_crit`` [s] and what governs each."""

    dt: float
    dt_crit: float
    governing: str
    critical: str
    contact_time: float

    @property
    def margin(self):
        """How many times the rule's dt fits in the stability limit."""
        return self.dt_crit / self.dt


def _mix(a, b):
    return 0.5 * (a + b)


def pair_properties(ma, mb, wall=False):
    """Interaction properties of materials ``ma`` (sphere) and ``mb`` (sphere or wall)."""
    if wall:
        e, mu, mur = mb.restitution, mb.friction, mb.rolling_friction
    else:
        e = _mix(ma.restitution, mb.restitution)
        mu = _mix(ma.friction, mb.friction)
        mur = _mix(ma.rolling_friction, mb.rolling_friction)
    out = dict(zeta=damping_ratio_from_restitution(e), mu=mu,
               rns=_mix(ma.stiffness_ratio, mb.stiffness_ratio),
               rzs=_mix(ma.damping_ratio, mb.damping_ratio), mur=mur,
               etar=_mix(ma.rolling_damping, mb.rolling_damping), estar=0.0, gstar=0.0)
    if ma.youngs_modulus is not None and mb.youngs_modulus is not None:
        ea, eb, na, nb = ma.youngs_modulus, mb.youngs_modulus, ma.poisson_ratio, mb.poisson_ratio
        out["estar"] = 1.0 / ((1 - na * na) / ea + (1 - nb * nb) / eb)
        out["gstar"] = 1.0 / (2 * (2 - na) * (1 + na) / ea + 2 * (2 - nb) * (1 + nb) / eb)
    return out


PAIR_FIELDS = ("zeta", "mu", "rns", "rzs", "mur", "etar", "estar", "gstar")


def _representatives(radius, mass, kbody):
    """Indices of the spheres that can make the stiffest, lightest contacts."""
    if len(radius) == 0:
        return np.zeros(0, int)
    return np.unique([np.argmin(mass), np.argmax(kbody), np.argmax(kbody / mass),
                      np.argmin(radius)])


def _modes(law, pr, kn, M, rstar, ir, v_ref):
    """(name, omega, zeta, duration) of each mode of one contact."""
    zeta = pr["zeta"]
    out = []
    if law == "linear":
        wn = math.sqrt(kn / M)
        out.append(("normal", wn, zeta, math.pi / (wn * math.sqrt(max(1 - zeta * zeta, 1e-300)))))
        ks, kroll = pr["rns"] * kn, kn
        zt = pr["rzs"] * zeta * math.sqrt(3.5 * kn / ks) if ks > 0 else 0.0
    else:
        estar = pr["estar"]
        dmax = (15 * M * v_ref ** 2 / (16 * estar * math.sqrt(rstar))) ** 0.4
        sn = 2 * estar * math.sqrt(rstar * dmax)
        wn = math.sqrt(sn / M)
        zn = zeta * math.sqrt(5.0 / 6.0)
        out.append(("normal", wn, zn, HERTZ_DURATION * dmax / v_ref))
        ks = 8 * pr["gstar"] * math.sqrt(rstar * dmax)
        kroll = sn
        zt = zn * math.sqrt(3.5)
    if pr["mu"] > 0 and ks > 0:
        wt = math.sqrt(3.5 * ks / M)
        out.append(("tangential", wt, zt, math.pi / (wt * math.sqrt(max(1 - zt * zt, 1e-300)))))
    if pr["mur"] > 0:
        kr = 2.25 * kroll * pr["mur"] ** 2 * rstar ** 2
        wr = math.sqrt(kr / ir)
        zr = pr["etar"]
        out.append(("rolling", wr, zr, math.pi / (wr * math.sqrt(max(1 - zr * zr, 1e-300)))))
    return out


def _entries(scene):
    """Sphere-like entries of the rule: free spheres, then one per clump member with the
    smallest effective mass a contact on that clump can have,
    ``1/M = 1/m + rho_max^2/I_min`` (rho_max: the farthest member surface point from the
    centroid, I_min: the smallest principal moment), which covers the clump's rotation at
    off-centre contacts; the rolling inertia of a member is I_min."""
    s = scene.spheres
    mats = scene.materials
    dens = np.array([mats[m].density for m in s["material"]])
    mass = dens * 4.0 / 3.0 * math.pi * s["radius"] ** 3
    irr = 1.4 * mass * s["radius"] ** 2
    if not scene.clumps:
        return s, mass, irr
    rad, mat, fx, ms, ir = [s["radius"]], [s["material"]], [s["fixed"]], [mass], [irr]
    for c in scene.clumps:
        t = scene.templates[c["template"]]
        m, _, I, _ = t.mass_properties(mats[c["material"]].density)
        meff = 1.0 / (1.0 / m + t.bounding_radius() ** 2 / I.min())
        n = len(t)
        rad.append(t.radii)
        mat.append(np.full(n, c["material"], np.int32))
        fx.append(np.full(n, c["fixed"]))
        ms.append(np.full(n, meff))
        ir.append(np.full(n, I.min()))
    return ({"radius": np.concatenate(rad), "material": np.concatenate(mat),
             "fixed": np.concatenate(fx)}, np.concatenate(ms), np.concatenate(ir))


def time_step(scene, icont=1, impact_velocity=1.0):
    """Apply the rule to a scene; returns a `TimeStepReport`.

    Parameters
    ----------
    scene : ballast.Scene
    icont : int
        Legacy refinement factor: ``dt = T/(50 icont)``.
    impact_velocity : float
        Reference impact speed [m/s] of the Hertz law's stiffness.
    """
    if int(icont) != icont or icont < 1:
        raise ValueError(f"icont must be an integer >= 1, got {icont!r}")
    mats = scene.materials
    best_dt = (math.inf, "none")
    best_crit = (math.inf, "none")
    tbc_min = math.inf
    s, mass, irr = _entries(scene)
    if len(s["radius"]) == 0:
        return TimeStepReport(1e-5, math.inf, "no spheres", "none", math.inf)
    radius = s["radius"]
    kb = np.array([mats[m].body_stiffness(r) for m, r in zip(s["material"], radius)])
    free = ~s["fixed"]
    reps = {}
    for mi in np.unique(s["material"]):
        sel = np.flatnonzero((s["material"] == mi) & free)
        if sel.size:
            reps[int(mi)] = sel[_representatives(radius[sel], mass[sel], kb[sel])]
    # fixed spheres are touched by free ones like rigid walls of their own material
    fixed_mats = {int(m) for m in np.unique(s["material"][s["fixed"]])}

    def consider(label, pr, kn, M, rstar, ir):
        nonlocal best_dt, best_crit, tbc_min
        for name, w, z, dur in _modes(scene.contact_law, pr, kn, M, rstar, ir, impact_velocity):
            crit = 2.0 * (math.sqrt(1 + z * z) - z) / w
            dt = min(dur / (STEPS_PER_CONTACT * icont), SAFETY * crit)
            if name == "normal":
                tbc_min = min(tbc_min, dur)
            if dt < best_dt[0]:
                best_dt = (dt, f"{name} mode of {label}")
            if crit < best_crit[0]:
                best_crit = (crit, f"{name} mode of {label}")

    keys = sorted(reps)
    wall_mats = {w.material for w in scene.walls} | fixed_mats
    lone_only = not wall_mats and all(np.count_nonzero((s["material"] == a) & free) < 2
                                      for a in keys) and len(keys) < 2
    for ai, a in enumerate(keys):
        for b in keys[ai:]:
            if a == b and np.count_nonzero((s["material"] == a) & free) < 2 and not lone_only:
                continue          # a lone sphere cannot collide with its own material
                                  # (unless nothing else can collide: keep a finite rule)
            pr = pair_properties(mats[a], mats[b])
            for i in reps[a]:
                for j in reps[b]:
                    kn = 2 * kb[i] * kb[j] / (kb[i] + kb[j])
                    M = mass[i] * mass[j] / (mass[i] + mass[j])
                    rstar = radius[i] * radius[j] / (radius[i] + radius[j])
                    ii, ij = irr[i], irr[j]
                    consider(f"{mats[a].name}-{mats[b].name} spheres", pr, kn, M, rstar,
                             ii * ij / (ii + ij))
    for a in keys:
        for wm in sorted(wall_mats):
            pr = pair_properties(mats[a], mats[wm], wall=True)
            for i in reps[a]:
                kw = mats[wm].body_stiffness(radius[i])
                kn = 2 * kb[i] * kw / (kb[i] + kw)
                consider(f"{mats[a].name} sphere on a {mats[wm].name} wall", pr, kn, mass[i],
                         radius[i], irr[i])
    for name, w_one, w_bound in bond_modes(scene, mass, radius, free):
        crit = 2.0 / w_bound
        dt = min(math.pi / w_one / (STEPS_PER_CONTACT * icont), SAFETY_BONDS * crit / icont)
        if dt < best_dt[0]:
            best_dt = (dt, f"{name} mode of the bonds")
        if crit < best_crit[0]:
            best_crit = (crit, f"{name} mode of the bonds")
    return TimeStepReport(best_dt[0], best_crit[0], best_dt[1], best_crit[1], tbc_min)


def bond_modes(scene, mass, radius, free):
    """(mode, largest single-bond omega, Gershgorin bound of omega) [rad/s] of the bonds."""
    nb = len(scene.bonds)
    if nb == 0:
        return []
    b = scene.bonds.arrays(scene)
    i, j = b["ij"][:, 0], b["ij"][:, 1]
    par = b["par"]
    contact = b["model"] == 1
    im = np.where(free, 1.0 / mass, 0.0)
    iI = np.where(free, 1.0 / (0.4 * mass * radius ** 2), 0.0)
    x = scene.spheres["center"]
    L = np.linalg.norm(x[j] - x[i], axis=1)
    delta = radius[i] + radius[j] - L
    ai, aj = radius[i] - 0.5 * delta, radius[j] - 0.5 * delta
    area = np.where(contact, 1.0, par[:, 5])
    kn, ks = par[:, 1] * area, par[:, 2] * area
    kb = np.where(contact, 0.0, par[:, 1] * par[:, 6])
    kt = np.where(contact, 0.0, par[:, 2] * par[:, 7])
    out = []
    n = len(mass)
    for name, k, ci, cj in (("normal", kn, im[i], im[j]),
                            ("shear", ks, im[i] + ai ** 2 * iI[i], im[j] + aj ** 2 * iI[j]),
                            ("bending", kb, iI[i], iI[j]), ("twisting", kt, iI[i], iI[j])):
        w2_one = k * (ci + cj)
        if not np.any(w2_one > 0):
            continue
        row = np.zeros(n)
        np.add.at(row, i, k * ci * (1.0 + free[j]))
        np.add.at(row, j, k * cj * (1.0 + free[i]))
        out.append((name, math.sqrt(w2_one.max()), math.sqrt(max(row.max(), w2_one.max()))))
    return out
