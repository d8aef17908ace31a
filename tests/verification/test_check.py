"""`ballast check SCENE`: dt, margins, cost and the warnings of issue 8 part 4."""
import math

import pytest

import ballast
from ballast.check import MIN_STEPS_PER_REBUILD, check_scene
from ballast.cli import main


def _scene(youngs=1e8, rolling=0.1, skin=None, steps=1000, v=0.0):
    s = ballast.Scene(gravity=(0, 0, -9.81), skin=skin)
    s.add_material("g", density=2700.0, youngs_modulus=youngs, restitution=0.4, friction=0.6,
                   rolling_friction=rolling)
    for k in range(4):
        s.add_sphere((0.05 * k, 0, 0.05), 0.02, "g", velocity=(0, 0, -v))
    s.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    s.run_settings = {"steps": steps}
    return s


def test_reports_rule_margin_and_cost():
    rep = check_scene(_scene(), probe_steps=50)
    # the rule's dt is the one Simulation uses; margin = dt_crit/dt, >= 1/SAFETY = 10
    sim = ballast.Simulation(_scene(), progress=False)
    assert rep.dt == rep.dt_rule == sim.dt
    assert rep.margin == pytest.approx(sim.timestep.dt_crit / sim.dt)
    assert rep.margin >= 10 - 1e-9
    assert rep.steps == 1000 and rep.wall_time == pytest.approx(1000 * rep.seconds_per_step)
    assert rep.warnings == []


def test_warns_single_spheres_without_rolling_friction_for_shape_outputs():
    rep = check_scene(_scene(rolling=0.0), outputs=["repose"], probe_steps=10)
    assert any("rolling friction" in w and "repose" in w for w in rep.warnings)
    assert not check_scene(_scene(rolling=0.0), probe_steps=10).warnings   # no output asked


def test_warns_impractically_stiff_material_with_the_modulus_that_fits():
    # 1e7 steps of this scene: with a budget of 1e-4 h (0.36 s) the run does not fit; wall time
    # goes as sqrt(E), so the modulus that fits is E (budget/wall)^2
    rep = check_scene(_scene(youngs=1e10, steps=10_000_000), budget_hours=1e-4, probe_steps=50)
    w = [x for x in rep.warnings if "stiff" in x]
    assert len(w) == 1
    f = (0.36 / rep.wall_time) ** 2
    assert f"{1e10 * f:.3g} Pa" in w[0]


def test_warns_skin_too_small_for_the_velocities():
    # 5 m/s impacts with a 1 um skin: a sphere crosses half the skin in far fewer than
    # MIN_STEPS_PER_REBUILD steps
    rep = check_scene(_scene(skin=1e-6, v=5.0), probe_steps=10)
    w = [x for x in rep.warnings if "skin" in x]
    assert len(w) == 1
    # the skin it asks for lets the fastest sphere (5 m/s; free fall over the 5 cm scene gives
    # only 1 m/s) take MIN_STEPS_PER_REBUILD steps per half skin; printed to 3 digits
    need = 2 * MIN_STEPS_PER_REBUILD * 5.0 * rep.dt
    assert float(w[0].split("at least ")[1].split(" m")[0]) == pytest.approx(need, rel=5e-3)
    # a generous skin gives no warning
    assert not [x for x in check_scene(_scene(skin=0.01, v=5.0), probe_steps=10).warnings
                if "skin" in x]


def test_cli_check(tmp_path, capsys):
    path = tmp_path / "s.toml"
    s = _scene(rolling=0.0)
    path.write_text(s.to_toml())
    assert main(["check", str(path), "--for", "porosity", "--probe-steps", "20"]) == 0
    out = capsys.readouterr().out
    assert "dt rule:" in out and "margin x" in out and "cost: 1000 steps" in out
    assert "WARNING" in out and "porosity" in out
    assert main(["check", str(path), "--for", "colour"]) == 2


def test_scene_without_possible_contacts_keeps_a_finite_rule():
    # one sphere, no walls: no contact is possible, so the rule takes T_bc from a pair of
    # two such spheres (it must never give dt = inf, whose first step is NaN)
    s = ballast.Scene()
    s.add_material("g", density=2700.0, normal_stiffness=1e6)
    s.add_sphere((0, 0, 0), 0.02, "g")
    two = ballast.Scene()
    two.add_material("g", density=2700.0, normal_stiffness=1e6)
    two.add_spheres([(0, 0, 0), (1, 0, 0)], 0.02, "g")
    rep = check_scene(s, probe_steps=1)
    assert math.isfinite(rep.dt)
    assert rep.dt == pytest.approx(ballast.Simulation(two, progress=False).dt, rel=1e-12)


# ---------------------------------------------------------------- stones vs chart (b)
def _clump_scene(members, rolling=0.0):
    """Clumps of ``members`` spheres in a row (one template per entry), on a floor."""
    s = ballast.Scene(gravity=(0, 0, -9.81))
    s.add_material("g", density=2700.0, normal_stiffness=1e5, restitution=0.4, friction=0.6,
                   rolling_friction=rolling)
    for k, m in enumerate(members):
        # coarse grid: only the mass properties' accuracy depends on it, not the warning
        t = ballast.ClumpTemplate([(0.01 * j, 0, 0) for j in range(m)], [0.008] * m,
                                  resolution=8)
        s.add_clump(t, (0, 0.05 * k, 0.02), material="g")      # rows side by side in y
    s.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    s.run_settings = {"steps": 100}
    return s


def test_spheres_per_stone_is_the_measured_choice():
    # SPHERES_PER_STONE is read off chart (b): docs/accuracy.json holds the choice that
    # benchmarks/accuracy.py made (choose_stones: cheapest clump shown within 2 % of the
    # 32-sphere answer at 90 % confidence, directly or on the trend; else 20)
    import json
    import os
    from ballast.check import SPHERES_PER_STONE
    path = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "accuracy.json")
    choice = json.load(open(path))["choice"]
    for o, n in SPHERES_PER_STONE.items():
        assert n == choice[f"spheres_per_stone({o})"], o



def test_unresolved_outputs_are_those_the_chart_did_not_resolve():
    # choose_stones records per output whether a clump was shown within 2 % (directly or on
    # the trend); the warnings of `ballast check` say which entries are the fallback
    import json
    import os
    from ballast.check import OUTPUTS, UNRESOLVED
    path = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "accuracy.json")
    choice = json.load(open(path))["choice"]

    assert sorted(UNRESOLVED) == sorted(o for o in OUTPUTS
                                        if choice[f"status({o})"] == "unresolved")


@pytest.mark.parametrize("output", ["porosity", "repose", "settlement"])
def test_warns_clumps_coarser_than_the_chart(output):
    from ballast.check import SPHERES_PER_STONE
    need = SPHERES_PER_STONE[output]
    fine = check_scene(_clump_scene([need, need + 1]), outputs=[output], probe_steps=5)
    assert not [w for w in fine.warnings if "spheres per stone" in w]
    if need > 1:
        rep = check_scene(_clump_scene([need - 1, need, 1]), outputs=[output], probe_steps=5)
        w = [x for x in rep.warnings if "spheres per stone" in x]
        # two of the three clumps are coarse, the fewest has 1 member
        assert len(w) == 1 and "2 of 3 clumps" in w[0] and "fewest 1" in w[0]
        assert f"at least {need} spheres" in w[0] and output in w[0]


def test_single_spheres_against_the_chart(monkeypatch):
    import ballast.check as chk
    # with rolling friction a single sphere passes only where the chart says one suffices
    monkeypatch.setitem(chk.SPHERES_PER_STONE, "porosity", chk.ROLLING_SPHERE)
    assert not check_scene(_scene(rolling=0.1), outputs=["porosity"], probe_steps=5).warnings
    monkeypatch.setitem(chk.SPHERES_PER_STONE, "porosity", 8)
    w = check_scene(_scene(rolling=0.1), outputs=["porosity"], probe_steps=5).warnings
    assert len(w) == 1 and "clumps of at least 8 spheres" in w[0]
