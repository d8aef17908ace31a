"""The time-step rule and the stability limit (DESIGN.md sec. 2; verification.md sec. 4).

For every kind of contact the scene can form (sphere-sphere between the materials present, and
sphere-wall for every wall material), evaluated for the stiffest and lightest spheres of each
material, three modes are considered:

* normal: ``omega_n = sqrt(Kn/M)``, contact duration ``T_bc = pi/(omega_n sqrt(1 - zeta^2))``;
* tangential stick (when ``mu > 0``): solid spheres have a tangential effective inverse mass 3.5x
  the normal one, so ``omega_t = sqrt(3.5 Ks/M)`` (1.87 omega_n for ``rns = 1``);
* rolling (when ``mu_r > 0``): ``omega_r = sqrt(kr/Ir)``.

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
    s = scene.spheres
    mats = scene.materials
    best_dt = (math.inf, "none")
    best_crit = (math.inf, "none")
    tbc_min = math.inf
    if scene.n_spheres == 0:
        return TimeStepReport(1e-5, math.inf, "no spheres", "none", math.inf)
    radius = s["radius"]
    dens = np.array([mats[m].density for m in s["material"]])
    mass = dens * 4.0 / 3.0 * math.pi * radius ** 3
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
                    ii, ij = 1.4 * mass[i] * radius[i] ** 2, 1.4 * mass[j] * radius[j] ** 2
                    consider(f"{mats[a].name}-{mats[b].name} spheres", pr, kn, M, rstar,
                             ii * ij / (ii + ij))
    for a in keys:
        for wm in sorted(wall_mats):
            pr = pair_properties(mats[a], mats[wm], wall=True)
            for i in reps[a]:
                kw = mats[wm].body_stiffness(radius[i])
                kn = 2 * kb[i] * kw / (kb[i] + kw)
                consider(f"{mats[a].name} sphere on a {mats[wm].name} wall", pr, kn, mass[i],
                         radius[i], 1.4 * mass[i] * radius[i] ** 2)
    return TimeStepReport(best_dt[0], best_crit[0], best_dt[1], best_crit[1], tbc_min)
