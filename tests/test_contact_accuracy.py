"""Contact accuracy at the rule's time step (issue 15; docs/accuracy.md section (d)).

The impacts run through the public API with g = 0, many independent impacts in one simulation
(benchmarks/contact_accuracy.py `impacts`: spheres far apart, each hitting the plane z = 0, or
pairs of equal spheres), at the rule's dt (T_bc/50 for a frictionless normal impact).
"""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
from contact_accuracy import impacts  # noqa: E402

PHASES = np.linspace(0.05, 0.95, 7)


@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-wall"])
def test_restitution_as_requested_at_rule_dt(wall):
    # linear law: the requested e in 0.1-0.95 is realised within 0.5 % at every landing phase
    # (the onset and end of the contact inside a step are integrated, ext/contact.c, and the
    # dashpot is corrected for the half-step lag of velocity Verlet, discrete_ratio). Measured
    # (benchmarks/contact_accuracy.py): at most 0.2 % (e = 0.1); before this change -13 % to
    # -4 % at e = 0.1 and -7 % to -0.8 % at e = 0.2, depending on the phase
    for e in (0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 0.95):
        out = impacts(e=e, phases=PHASES, wall=wall)
        rel = np.abs(out["e"][0] - e) / e
        assert rel.max() <= 5e-3, (e, out["e"][0])


def test_restitution_elastic_unchanged():
    # e = 1: no dashpot, the symplectic integrator keeps the speed to 2e-5 (verification.md 2.1)
    out = impacts(e=1.0, phases=PHASES, wall=True)
    assert np.abs(out["e"][0] - 1.0).max() <= 2e-5


@pytest.mark.parametrize("case", [(1.0, 0.98, 0.1, 10.0), (1.0, 0.5, 0.1, 10.0),
                                  (0.82, 0.5, 0.1, 10.0), (2.0 / 7.0, 0.5, 0.5, 5.0)],
                         ids=["Ks=Kn,e=0.98", "Ks=Kn,e=0.5", "Ks=0.82Kn,e=0.5", "Ks=2/7Kn,e=0.5"])
def test_tangential_restitution_independent_of_landing_phase(case):
    # the same oblique impact started at 7 phases inside a step: the tangential restitution
    # (contact-point velocity ratio) may vary by 1e-3 at most (measured 1e-4 to 7e-4 here).
    # Before the onset, end and cap-collapse treatment (ext/contact.c) these cases spread over
    # 0.01-0.05. Not yet so at 1-5 degrees with e >= 0.98 and mu >= 0.3, where the contact
    # slips only in its last step: up to 0.031 (docs/accuracy.md (d))
    rns, e, mu, angle = case
    out = impacts(e=e, mu=mu, rns=rns, angles=(angle,), phases=PHASES)
    assert np.ptp(out["et"][0]) <= 1e-3, out["et"][0]


@pytest.mark.parametrize("case", [(1.0, 0.98, 0.1, 10.0), (1.0, 0.98, 0.3, 45.0),
                                  (2.0 / 7.0, 1.0, 0.3, 5.0), (0.82, 0.98, 0.3, 2.0)])
def test_oblique_converged_at_rule_dt(case):
    # the rule's dt against dt/50 of the same code: tangential restitution and spin R w'/v_t
    # within 0.005 (0.5 % of the incident tangential speed), rebound angle within 0.2 deg
    rns, e, mu, angle = case
    kw = dict(e=e, mu=mu, rns=rns, angles=(angle,), phases=(0.37,))
    o, ref = impacts(**kw), impacts(dt_factor=1.0 / 50, **kw)
    assert abs(o["et"][0, 0] - ref["et"][0, 0]) <= 5e-3
    assert abs(o["spin"][0, 0] - ref["spin"][0, 0]) <= 5e-3
    assert abs(o["angle"][0, 0] - ref["angle"][0, 0]) <= 0.2


def test_rigid_lever_arm_option():
    # gross sliding on a wall (verification.md 2.3): R w' = 2.5 mu (1 + e) v_n for a rigid
    # sphere. With the contact-point arm R - delta (the default) the spin impulse is applied
    # at a shorter arm, so R w' comes out lower by about the mean overlap over R; the rigid arm
    # R gives the rigid-body answer (to 0.2 %: the tensile tail of the unclamped dashpot, which
    # the cap excludes). k = 1e5 N/m: peak overlap 0.6 % of R at this normal speed
    e, mu, angle = 0.9, 0.1, 80.0
    vn = math.cos(math.radians(angle))
    kw = dict(e=e, mu=mu, angles=(angle,), phases=(0.37,), wall=True)
    rig = impacts(lever_arm="rigid", **kw)
    con = impacts(**kw)
    vt = math.sin(math.radians(angle))
    want = 2.5 * mu * (1 + rig["e"][0, 0]) * vn / vt        # R w'/v_t
    assert rig["spin"][0, 0] == pytest.approx(want, rel=2e-3)
    assert con["spin"][0, 0] < rig["spin"][0, 0]
