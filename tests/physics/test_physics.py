"""Physics of the thesis model: settling, a moving liquid without viscosity, density trends."""

from pathlib import Path

import numpy as np

from sphcli.models import load_scenario
from sphcli.models.ddr.model import DDRModel
from sphcli.numerics.measures import mean_nearest_neighbour_distance

THESIS = Path(__file__).resolve().parents[2] / "scenarios" / "thesis.toml"


def run_observed(overrides, steps, every=50):
    m = DDRModel(load_scenario(THESIS, overrides).scenario)
    series = []
    for _ in range(steps // every):
        div = m.advance(every)
        assert div is None, div.message
        series.append(m.frame(["density"]))
    return m, series


def test_viscous_pool_settles():
    """The thesis pool with viscosity, at 4 sub-steps (settling, not accuracy, is tested)."""
    m, frames = run_observed([("ddr.viscosity_linear", 0.3), ("ddr.viscosity_quadratic", 0.1),
                              ("simulation.substeps", 4)], 3000)
    ke = np.array([f.observables["kinetic_energy"] for f in frames])
    last = frames[-1]
    r = m.scenario.ddr.radius
    assert np.all(np.isfinite(last.position))
    w, h = m.scenario.domain.size
    margin = r
    assert np.all((last.position > -margin) & (last.position < np.array([w, h]) + margin))
    assert ke[-1] <= ke.max() / 10, (ke.max(), ke[-1])
    mean_rho = last.observables["mean_density"]
    assert abs(mean_rho - m.scenario.ddr.rest_density) <= 0.3 * m.scenario.ddr.rest_density, mean_rho


def test_thesis_without_viscosity_keeps_its_energy_and_keeps_moving():
    """The thesis exactly (sigma = beta = 0) at scenarios/thesis.toml's 32 sub-steps:
    1000 steps, the energy (kinetic + gravity + pair potential + springs) stays within
    0.1 % of its start (measured max |drift| 0.0094 %; 100,000 steps: tests/validation),
    never at rest (Stoermer-Verlet on a conservative system), still a liquid. The same
    1000 steps at 4 sub-steps heat by more than 1 % (measured +2.1 %): the check sees a
    too-coarse step."""
    m, frames = run_observed([("simulation.steps", 1000)], 1000, every=100)
    e0 = DDRModel(load_scenario(THESIS).scenario).energy()  # the same start state
    drift = np.array([f.observables["energy"] for f in frames]) / e0 - 1.0
    assert np.abs(drift).max() < 1e-3, drift
    ke = np.array([f.observables["kinetic_energy"] for f in frames])
    assert np.all(ke > 0.02), ke.min()  # keeps moving
    rho = frames[-1].fields["density"]
    assert np.median(rho) > 0.4 * m.scenario.ddr.rest_density  # not a gas
    coarse, frames4 = run_observed([("simulation.substeps", 4)], 1000, every=1000)
    e4 = DDRModel(load_scenario(THESIS, [("simulation.substeps", 4)]).scenario).energy()
    assert frames4[-1].observables["energy"] / e4 - 1.0 > 0.01


def test_rest_density_packs_tighter():
    """Thesis figures 5-7: rho0 = 25 packs tighter than 10, 10 tighter than 5 (8 sub-steps,
    which rho0 = 25 needs when started at its rest spacing)."""
    dist = {}
    for rho0 in (5.0, 10.0, 25.0):
        m, frames = run_observed([("ddr.rest_density", rho0), ("simulation.substeps", 8),
                                  ("ddr.viscosity_linear", 0.3), ("ddr.viscosity_quadratic", 0.1)],
                                 800, every=400)
        dist[rho0] = mean_nearest_neighbour_distance(frames[-1].position, 6.0)
    assert dist[5.0] > dist[10.0] > dist[25.0], dist


def obstacle_run(response):
    path = THESIS.parent / "obstacle.toml"
    m = DDRModel(load_scenario(path, [("ddr.obstacle_response", response)]).scenario)
    x0, y0, x1, y1 = m.scenario.obstacles[0].region
    deepest, most_on_top = 0.0, 0
    for _ in range(60):
        assert m.advance(20) is None
        x, y = m.frame([]).position.T
        inside = (x > x0) & (x < x1) & (y > y0) & (y < y1)
        if inside.any():
            depth = np.minimum.reduce([x[inside] - x0, x1 - x[inside], y[inside] - y0,
                                       y1 - y[inside]])
            deepest = max(deepest, float(depth.max()))
        most_on_top = max(most_on_top, int(np.sum((y > y1) & (x > x0) & (x < x1))))
    return deepest, most_on_top


def test_obstacle_stops_the_falling_block():
    """The shipped obstacle (response 1/3) catches the whole block (no particle deeper than
    r/4); the thesis's 1/30 lets it sink to the obstacle's middle (5 = half its thickness)."""
    deepest, on_top = obstacle_run(1 / 3)
    assert deepest < 1.5 and on_top >= 450, (deepest, on_top)
    deepest_soft, _ = obstacle_run(1 / 30)
    assert deepest_soft > 4.0, deepest_soft


def test_attract_pulls_toward_the_pointer():
    path = THESIS.parent / "pointer.toml"
    m = DDRModel(load_scenario(path).scenario)
    c = np.array(m.scenario.interactions[0].center)
    d0 = np.linalg.norm(m.frame([]).position - c, axis=1).mean()
    assert m.advance(800) is None
    d1 = np.linalg.norm(m.frame([]).position - c, axis=1).mean()
    assert d1 < 0.8 * d0, (d0, d1)


def test_divergence_is_detected_with_the_knob():
    m = DDRModel(load_scenario(THESIS, [("simulation.substeps", 1)]).scenario)
    div = m.advance(200)
    assert div is not None
    assert div.criterion in ("displacement", "outside the box", "non-finite position")
    assert div.message.startswith(f"diverged at step {div.step}: ")
    assert "simulation.substeps" in div.message
    assert len(div.particle_ids) >= 1
