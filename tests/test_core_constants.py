"""The core's enum values and limits come from its header (through `ballast._core`), and the
operations' declared interface (keys, provided history values, restored state).

Each check compares the Python side with the header's values or with the documented
behaviour exactly (integers and names: no tolerance).
"""
import re

import numpy as np
import pytest

import ballast
from ballast import _core, bonds, runfile
from ballast.errors import InputError
from ballast.scene import CONTACT_LAWS, ConstantVelocity, Fixed, Sinusoid


def test_names_and_codes_are_the_headers():
    assert set(CONTACT_LAWS) == set(_core.CONTACT_LAWS)
    assert (_core.LAW_LINEAR, _core.LAW_HERTZ) == (0, 1)
    for m in (Fixed(), ConstantVelocity((0, 0, 1)), Sinusoid((0, 0, 1e-3), 5.0)):
        assert m.kind == _core.MOTIONS[m.to_dict()["type"]]
        assert len(m.params()) == _core.MOTION_NPAR
    assert bonds.MODELS == _core.BOND_MODELS
    # the run file documents its bond_model codes: they are the core's
    v = {v.name: v for v in runfile.ROOT_VARIABLES}["bond_model"]
    documented = {name: int(code) for code, name in re.findall(r"(\d) (\w+)", v.long_name)}
    assert documented == _core.BOND_MODELS
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("rock", density=2650.0, youngs_modulus=1e9)
    a = sc.add_sphere((0, 0, 0), 0.01, "rock")
    b = sc.add_sphere((0.02, 0, 0), 0.01, "rock")
    sc.add_bond(a, b, normal_stiffness=5e10, shear_stiffness=2e10, tensile_strength=1e6,
                shear_strength=1e6)
    arr = sc.bonds.arrays(sc)
    assert arr["par"].shape == (1, _core.BOND_NPAR)
    sim = ballast.Simulation(sc, progress=False)
    lay = sim.checkpoint_layout()
    assert lay["bond_state"][1] == (_core.BOND_NSTATE,)
    assert lay["pair_history"][1] == (_core.HISTORY_NVAL,)
    assert lay["wall_motion"][1] == (1 + _core.MOTION_NPAR,)


def _one_sphere(**kw):
    sc = ballast.Scene(gravity=(0, 0, -9.81))
    sc.add_material("m", density=1000.0, normal_stiffness=1e4)
    sc.add_sphere((0, 0, 0.2), 0.1, "m")
    sc.add_plane((0, 0, 0), (0, 0, 1), "m", name="floor")
    return ballast.Simulation(sc, progress=False, **kw)


def test_wall_slots_limit_is_the_cores():
    assert _one_sphere(wall_slots=_core.MAX_WALL_SLOTS).wall_slots == _core.MAX_WALL_SLOTS
    with pytest.raises(InputError, match=f"wall_slots <= {_core.MAX_WALL_SLOTS}"):
        _one_sphere(wall_slots=_core.MAX_WALL_SLOTS + 1)


class _Load(ballast.Operation):
    provides = frozenset({"load"})

    def __init__(self, value, key=None, name="load"):
        self.value, self.key, self.name = value, key, name

    def history_values(self, sim):
        return {self.name: self.value}

    def state(self):
        return {"value": self.value}

    def restore(self, state):
        self.value = state["value"]


def test_declared_operations():
    sim = _one_sphere()
    sim.add(_Load(1.5, key="a"))
    assert sim.history_values() == {"load": 1.5}
    with pytest.raises(ValueError, match="key 'a'"):
        sim.add(_Load(2.0, key="a"))
    sim2 = _one_sphere()
    sim2.add(_Load(1.0))
    with pytest.raises(ValueError, match="provide the history variable 'load'"):
        sim2.add(_Load(2.0))
    sim3 = _one_sphere()
    sim3.add(_Load(1.0, name="pressure"))
    with pytest.raises(ValueError, match="does not declare"):
        sim3.history_values()


def test_operation_state_survives_a_restart(tmp_path):
    """The state of a keyed operation, floats included, comes back bit for bit; the wall
    motion a servo set comes back too, where the scene's motion is fixed."""
    sim = _one_sphere()
    value = 0.1 + 0.2                           # not a short decimal: repr must round-trip
    sim.add(_Load(value, key="load"))
    sim.set_wall_velocity("floor", (0, 0, 1.0 / 3.0))
    w = sim.add(ballast.RunWriter(tmp_path / "a.h5", every=10))
    sim.run(steps=25)
    w.close()
    cont = ballast.Simulation.restart(tmp_path / "a.h5")
    assert cont.restored_operations == {"load": {"value": value}}
    op = cont.add(_Load(0.0, key="load"))
    assert op.value == value and cont.restored_operations == {}
    assert np.array_equal(cont._core.wall_motions(), sim._core.wall_motions())
    sim.run(steps=10)
    cont.run(steps=10)
    assert np.array_equal(cont.wall_positions(), sim.wall_positions())
    assert np.array_equal(cont.spheres.position, sim.spheres.position)
