"""Bonds between spheres: the scene's bond table, strength scatter and the legacy mapping.

Three models (docs/bonds.md):

* ``"parallel"`` (Potyondy & Cundall 2004): a cemented disc of radius
  ``Rb = radius_multiplier * min(Ri, Rj)`` carrying force and moment; stiffnesses per area
  ``normal_stiffness``, ``shear_stiffness`` [Pa/m]; strengths ``tensile_strength``,
  ``shear_strength`` [Pa] compared with ``sigma = -Fn/A + |Ms| Rb/I`` and
  ``tau = |Fs|/A + |Mn| Rb/J``. It acts beside the pair's contact law.
* ``"contact"``: force only, springs ``normal_stiffness``, ``shear_stiffness`` [N/m] (default
  the contact law's ``Kn`` and ``rns Kn`` of the pair), strengths as forces [N]. While intact
  it replaces the pair's contact law.
* ``"cohesive"``: a parallel bond in every formula (force and moment, stiffnesses per area,
  stresses, strengths [Pa]) that replaces the pair's contact law while intact, as a contact
  bond does: one interaction per pair, the structure of YADE's cohesive law (CohFrictPhys with
  moments) and of peer scene S3. After a break the contact law takes over.

Example
-------
>>> import ballast
>>> scene = ballast.Scene(gravity=(0, 0, 0))
>>> _ = scene.add_material("rock", density=2650.0, youngs_modulus=1e9)
>>> a = scene.add_sphere((0, 0, 0), 0.01, "rock")
>>> b = scene.add_sphere((0.02, 0, 0), 0.01, "rock")
>>> scene.add_bond(a, b, normal_stiffness=5e10, shear_stiffness=2e10,
...                tensile_strength=1e6, shear_strength=1e6)
0
>>> round(float(scene.bonds.arrays(scene)["par"][0, 5]), 10)    # A = pi Rb^2 [m^2]
0.0003141593
"""
from __future__ import annotations

import math

import numpy as np

from . import _core
from .errors import InputError

#: bond model name -> the core's code (ballast_core.h, through `ballast._core`)
MODELS = dict(_core.BOND_MODELS)
MODEL_NAMES = {v: k for k, v in MODELS.items()}
COLUMNS = ("i", "j", "model", "radius_multiplier", "normal_stiffness", "shear_stiffness",
           "tensile_strength", "shear_strength")


class BondTable:
    """Columns of the scene's bonds, in the order added (the bond index)."""

    def __init__(self):
        self.cols = {c: [] for c in COLUMNS}

    def __len__(self):
        return len(self.cols["i"])

    def add(self, i, j, model, radius_multiplier, kn, ks, st, ss):
        for c, v in zip(COLUMNS, (i, j, model, radius_multiplier, kn, ks, st, ss)):
            self.cols[c].append(v)
        return len(self) - 1

    def column(self, name):
        dt = np.int64 if name in ("i", "j") else (object if name == "model" else np.float64)
        return np.array(self.cols[name], dtype=dt)

    def arrays(self, scene):
        """Arrays for the core: ij, model, par (radius, kn, ks, strengths, A, I, J)."""
        nb = len(self)
        r = np.asarray(scene.spheres["radius"], dtype=float)
        i, j = self.column("i"), self.column("j")
        rb = self.column("radius_multiplier") * np.minimum(r[i], r[j]) if nb else np.zeros(0)
        par = np.zeros((nb, _core.BOND_NPAR))
        par[:, 0] = rb
        par[:, 1] = self.column("normal_stiffness")
        par[:, 2] = self.column("shear_stiffness")
        par[:, 3] = self.column("tensile_strength")
        par[:, 4] = self.column("shear_strength")
        par[:, 5] = math.pi * rb ** 2
        par[:, 6] = math.pi * rb ** 4 / 4.0
        par[:, 7] = math.pi * rb ** 4 / 2.0
        model = np.array([MODELS[m] for m in self.cols["model"]], dtype=np.int32)
        return {"ij": np.ascontiguousarray(np.stack([i, j], axis=1).reshape(nb, 2)),
                "model": model, "par": par}

    def to_dict(self):
        return {c: (list(self.cols[c])) for c in COLUMNS}

    @classmethod
    def from_dict(cls, d):
        t = cls()
        n = len(d["i"])
        for c in COLUMNS:
            if len(d[c]) != n:
                raise InputError(f"bonds.{c}: expected {n} values like bonds.i, got {len(d[c])}",
                                 None, None, f"bonds.{c}")
            t.cols[c] = [int(v) if c in ("i", "j") else (str(v) if c == "model" else float(v))
                         for v in d[c]]
        return t


def _positive(v, name, allow_inf=False):
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(f"expected a number, got {v!r}", None, None, name) from None
    if not (x > 0) or (math.isinf(x) and not allow_inf) or math.isnan(x):
        raise InputError(f"expected a positive {'number' if allow_inf else 'finite number'}, "
                         f"got {v!r}", None, None, name)
    return x


def resolve_bond(scene, i, j, model, radius_multiplier, normal_stiffness, shear_stiffness,
                 tensile_strength, shear_strength, bond_modulus=None, kn_over_ks=None):
    """Validate one bond and fill in its default stiffnesses; returns the table row."""
    n = scene.n_spheres
    for name, v in (("i", i), ("j", j)):
        if int(v) != v or not (0 <= v < n):
            raise InputError(f"bond sphere {name} = {v!r} is not a sphere index (0..{n - 1})",
                             None, None, name)
    i, j = int(i), int(j)
    if i == j:
        raise InputError(f"a bond needs two different spheres, got i = j = {i}", None, None, "j")
    if model not in MODELS:
        raise InputError(f"expected model 'parallel', 'contact' or 'cohesive', got {model!r}",
                         None, None, "model")
    lam = _positive(radius_multiplier, "radius_multiplier")
    s = scene.spheres
    ri, rj = float(s["radius"][i]), float(s["radius"][j])
    mi, mj = scene.materials[s["material"][i]], scene.materials[s["material"][j]]
    if model != "contact":
        if normal_stiffness is None:
            e = bond_modulus if bond_modulus is not None else mi.youngs_modulus
            if e is None:
                raise InputError(f"a {model} bond needs normal_stiffness [Pa/m] or bond_modulus "
                                 "[Pa] (or a material with youngs_modulus)", None, None,
                                 "normal_stiffness")
            normal_stiffness = _positive(e, "bond_modulus") / (ri + rj)
        kn = _positive(normal_stiffness, "normal_stiffness")
        if shear_stiffness is None:
            shear_stiffness = kn / _positive(2.5 if kn_over_ks is None else kn_over_ks,
                                             "kn_over_ks")
        ks = _positive(shear_stiffness, "shear_stiffness")
    else:
        kb_i, kb_j = mi.body_stiffness(ri), mj.body_stiffness(rj)
        kpair = 2 * kb_i * kb_j / (kb_i + kb_j)
        kn = _positive(kpair if normal_stiffness is None else normal_stiffness,
                       "normal_stiffness")
        rns = 0.5 * (mi.stiffness_ratio + mj.stiffness_ratio)
        if shear_stiffness is None:
            shear_stiffness = (kn / kn_over_ks) if kn_over_ks is not None else rns * kn
        ks = _positive(shear_stiffness, "shear_stiffness")
    if tensile_strength is None or shear_strength is None:
        raise InputError("a bond needs tensile_strength and shear_strength ([Pa] parallel and "
                         "cohesive, [N] contact; inf for unbreakable)", None, None,
                         "tensile_strength" if tensile_strength is None else "shear_strength")
    st = _positive(tensile_strength, "tensile_strength", allow_inf=True)
    ss = _positive(shear_strength, "shear_strength", allow_inf=True)
    return i, j, model, lam, kn, ks, st, ss


def scatter(mean, n, rng, distribution=None, spread=0.0):
    """``n`` strengths with the given mean [Pa or N].

    distribution None: all equal to ``mean``; ``"normal"``: normal with coefficient of variation
    ``spread``, truncated below at 1e-3 mean (redrawn, so no bond starts broken);
    ``"weibull"``: Weibull with modulus ``spread`` (m) scaled so the mean is ``mean``.

    >>> rng = np.random.default_rng(1)
    >>> s = scatter(1e6, 20000, rng, "weibull", 3.0)
    >>> bool(abs(s.mean() / 1e6 - 1) < 0.01)
    True
    """
    mean = float(mean)
    if distribution is None or spread == 0:
        return np.full(n, mean)
    if distribution == "normal":
        out = mean * (1 + spread * rng.standard_normal(n))
        bad = out < 1e-3 * mean
        while bad.any():
            out[bad] = mean * (1 + spread * rng.standard_normal(int(bad.sum())))
            bad = out < 1e-3 * mean
        return out
    if distribution == "weibull":
        m = float(spread)
        if not m > 0:
            raise InputError(f"the Weibull modulus must be positive, got {spread!r}", None, None,
                             "strength_scatter")
        scale = mean / math.gamma(1 + 1 / m)
        return scale * rng.weibull(m, n)
    raise InputError(f"expected strength scatter 'normal' or 'weibull', got {distribution!r}",
                     None, None, "strength_scatter")


def contact_bond_from_stress(stress, ri, rj, radius_multiplier=1.0, bond_modulus=None):
    """A contact bond given in the terms of a parallel one (a strength [Pa], a bond modulus
    [Pa]), as the legacy keys give it: the strength force ``stress * pi Rb^2`` [N] and the
    normal stiffness ``bond_modulus * pi Rb^2 / (Ri + Rj)`` [N/m] (None without a modulus),
    ``Rb = radius_multiplier * min(Ri, Rj)`` [m]. Element-wise on arrays.

    >>> f, kn = contact_bond_from_stress(1e6, 0.01, 0.01, bond_modulus=1e9)
    >>> round(float(f), 3), round(float(kn), 1)
    (314.159, 15707963.3)
    """
    rb = radius_multiplier * np.minimum(ri, rj)
    force = stress * math.pi * rb ** 2
    kn = None if bond_modulus is None else bond_modulus * math.pi * rb ** 2 / (ri + rj)
    return force, kn


def legacy_bond_settings(legacy):
    """Bond defaults from the legacy keys ``BOND_MODEL``, ``BSTRENGTH``, ``RPBN``.

    ``BOND_MODEL``: ``P`` -> ``model="parallel"``, ``C`` -> ``model="contact"``.
    ``BSTRENGTH`` [Pa]: the tensile and the shear strength of a parallel bond; for a contact
    bond the strengths become forces ``BSTRENGTH * pi Rb^2`` (returned as
    ``strength_stress``, converted per bond by the agglomerate builder).
    ``RPBN`` [-]: the ratio of the strength to the bond modulus, so the bond modulus is
    ``Ebar = BSTRENGTH / RPBN`` and ``normal_stiffness = Ebar / (Ri + Rj)`` (parallel) or
    ``Ebar * pi Rb^2 / (Ri + Rj)`` [N/m] (contact); RPBN is thus the bond's normal strain at a
    tensile break. Missing keys give no default.

    >>> legacy_bond_settings({"BOND_MODEL": "C", "BSTRENGTH": 2e6, "RPBN": 1e-3})
    {'model': 'contact', 'strength_stress': 2000000.0, 'bond_modulus': 2000000000.0}
    """
    out = {}
    if "BOND_MODEL" in legacy:
        out["model"] = {"P": "parallel", "C": "contact"}[str(legacy["BOND_MODEL"]).upper()]
    if "BSTRENGTH" in legacy:
        out["strength_stress"] = float(legacy["BSTRENGTH"])
        if "RPBN" in legacy and float(legacy["RPBN"]) > 0:
            out["bond_modulus"] = float(legacy["BSTRENGTH"]) / float(legacy["RPBN"])
    return out
