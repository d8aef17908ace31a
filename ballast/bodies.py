"""Rigid clumps in a `Simulation`: the state arrays handed to the core and `BodyView`.

Member spheres follow the free spheres in the sphere arrays (clump by clump, members in
template order). Each member carries its body's mass as ``mass`` and ``1/mass`` as
``inv_mass``, so the contact laws see the whole clump's mass as the effective mass
(docs/clumps.md); ``inv_inertia`` of a member is that of the body's smallest principal moment
(rolling resistance only). Body arrays (float64): ``x`` centroid [m], ``v`` [m/s], ``q``
orientation (w, x, y, z) of the principal frame, ``w`` angular velocity [rad/s] (global
frame), ``f`` [N], ``t`` [N m] (last evaluation), ``fext`` [N], ``text`` [N m] (global),
``tbody`` [N m] (body frame), ``mass`` [kg], ``inertia`` (B, 3) principal moments [kg m^2].
"""
from __future__ import annotations

import numpy as np

from .clumps import quat_mul, quat_to_matrix

BODY_STATE = ("x", "v", "q", "w", "f", "t", "fext", "text", "tbody")


def build_bodies(scene):
    """(member sphere arrays dict, body arrays dict, per-template data list) for a scene."""
    mats = scene.materials
    cache = {}
    rows = {k: [] for k in ("center", "radius", "material", "velocity", "angular_velocity",
                            "mass", "inv_mass", "inv_inertia", "body")}
    B = len(scene.clumps)
    b = {k: np.zeros((B, 3)) for k in ("x", "v", "w", "f", "t", "fext", "text", "tbody",
                                       "inertia")}
    b["q"] = np.zeros((B, 4))
    b["mass"] = np.zeros(B)
    b["inv_mass"] = np.zeros(B)
    b["template"] = np.zeros(B, np.int32)
    b["rmax"] = np.zeros(B)
    mstart = [0]
    local = []
    for k, c in enumerate(scene.clumps):
        tpl = scene.templates[c["template"]]
        rho = mats[c["material"]].density
        key = (c["template"], rho)
        if key not in cache:
            cache[key] = tpl.body_frame(rho) + (tpl.bounding_radius(),)
        m, I, loc, qa, _, rmax = cache[key]
        q = quat_mul(c["orientation"], qa)
        q /= np.linalg.norm(q)
        R = quat_to_matrix(q)
        r = loc @ R.T
        X, V, W = c["center"], c["velocity"], c["angular_velocity"]
        if c["fixed"]:
            V, W = np.zeros(3), np.zeros(3)
        b["x"][k], b["v"][k], b["w"][k], b["q"][k] = X, V, W, q
        b["mass"][k] = m
        b["inv_mass"][k] = 0.0 if c["fixed"] else 1.0 / m
        b["inertia"][k] = I
        b["template"][k] = c["template"]
        b["rmax"][k] = rmax
        n = len(tpl)
        rows["center"].append(X + r)
        rows["radius"].append(tpl.radii)
        rows["material"].append(np.full(n, c["material"], np.int32))
        rows["velocity"].append(V + np.cross(W, r))
        rows["angular_velocity"].append(np.tile(W, (n, 1)))
        rows["mass"].append(np.full(n, m))
        rows["inv_mass"].append(np.full(n, b["inv_mass"][k]))
        rows["inv_inertia"].append(np.full(n, 0.0 if c["fixed"] else 1.0 / I.min()))
        rows["body"].append(np.full(n, k, np.int32))
        local.append(loc)
        mstart.append(mstart[-1] + n)
    if B:
        mem = {k: np.concatenate(v) for k, v in rows.items()}
    else:
        mem = dict(center=np.zeros((0, 3)), radius=np.zeros(0), material=np.zeros(0, np.int32),
                   velocity=np.zeros((0, 3)), angular_velocity=np.zeros((0, 3)),
                   mass=np.zeros(0), inv_mass=np.zeros(0), inv_inertia=np.zeros(0),
                   body=np.zeros(0, np.int32))
    b["mstart"] = np.array(mstart, np.int64)
    b["local"] = np.ascontiguousarray(np.vstack(local) if local else np.zeros((0, 3)))
    return mem, b


class BodyView:
    """Live views of the clump (rigid body) state: position (centroid) [m], velocity [m/s],
    orientation (w, x, y, z), angular_velocity [rad/s] (global frame), force [N], torque
    [N m] (about the centroid, last evaluation), external_force [N], external_torque [N m]
    (global, writable, added every step), body_torque [N m] (body principal frame,
    writable), mass [kg], inertia (B, 3) principal moments [kg m^2], template (index) and
    members(b) (sphere indices).

    >>> import ballast
    >>> sc = ballast.Scene(gravity=(0, 0, 0))
    >>> _ = sc.add_material("g", density=1000.0, normal_stiffness=1e4)
    >>> t = ballast.ClumpTemplate([(0, 0, 0), (0.01, 0, 0)], [0.01, 0.01])
    >>> sc.add_clump(t, center=(0, 0, 0), material="g", angular_velocity=(0, 0, 1.0))
    0
    >>> sim = ballast.Simulation(sc, progress=False)
    >>> sim.bodies.orientation.shape, sim.spheres.body.tolist()
    ((1, 4), [0, 0])
    """

    def __init__(self, sim):
        self._sim = sim

    def _b(self, name):
        b = self._sim._bodies
        if b is None:      # a scene without clumps: empty arrays of the documented shapes
            shape = {"q": (0, 4), "mass": (0,), "template": (0,), "mstart": (1,)}.get(name,
                                                                                    (0, 3))
            return np.zeros(shape, np.int64 if name in ("template", "mstart") else np.float64)
        return b[name]

    def _ro(self, name):
        a = self._b(name).view()
        a.flags.writeable = False
        return a

    def _set(self, name, value):
        self._b(name)[...] = value
        self._sim._core.request_build()
        self._sim._core.place_bodies()

    position = property(lambda self: self._ro("x"),
                        lambda self, v: self._set("x", v))
    orientation = property(lambda self: self._ro("q"),
                           lambda self, v: self._set("q", np.asarray(v) / np.linalg.norm(
                               np.asarray(v, float), axis=-1, keepdims=True)))
    velocity = property(lambda self: self._ro("v"), lambda self, v: self._set("v", v))
    angular_velocity = property(lambda self: self._ro("w"), lambda self, v: self._set("w", v))
    force = property(lambda self: self._ro("f"))
    torque = property(lambda self: self._ro("t"))
    mass = property(lambda self: self._ro("mass"))
    inertia = property(lambda self: self._ro("inertia"))
    template = property(lambda self: self._ro("template"))

    @property
    def external_force(self):
        return self._b("fext")

    @external_force.setter
    def external_force(self, value):
        self._b("fext")[...] = value

    @property
    def external_torque(self):
        return self._b("text")

    @external_torque.setter
    def external_torque(self, value):
        self._b("text")[...] = value

    @property
    def body_torque(self):
        return self._b("tbody")

    @body_torque.setter
    def body_torque(self, value):
        self._b("tbody")[...] = value

    def members(self, b):
        """Sphere indices of body ``b``."""
        ms = self._b("mstart")
        return np.arange(ms[b], ms[b + 1]) + self._sim._n_free

    def angular_momentum(self):
        """(B, 3) angular momentum about each centroid, global frame [kg m^2/s]."""
        R = quat_to_matrix(self._b("q"))
        wb = np.einsum("bji,bj->bi", R, self._b("w"))
        return np.einsum("bij,bj->bi", R, self._b("inertia") * wb)

    def kinetic_energy(self):
        """(B,) translational + rotational kinetic energy [J]."""
        R = quat_to_matrix(self._b("q"))
        wb = np.einsum("bji,bj->bi", R, self._b("w"))
        return 0.5 * self._b("mass") * (self._b("v") ** 2).sum(1) + 0.5 * (
            self._b("inertia") * wb ** 2).sum(1)

    def __len__(self):
        return len(self._b("mass"))
