"""MuJoCo's rangefinder sectors against the paper's geometric virtual sensors."""

import numpy as np
import pytest

from psomfb.oda import sector_vector_geometric
from sim.physics import NavigationPhysics
from sim.scene import scene_xml
from tests.helpers import write_scenario
from world.scenario import load_scenario

R_ROBOT, R_OBS, SR = 0.3, 0.3, 0.8
LIMIT = R_ROBOT + SR


@pytest.fixture(scope="module")
def sensor_physics(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sensors")
    path = write_scenario(tmp, start=(0.0, 0.0), goal=(20.0, 20.0), radius=R_ROBOT,
                          obstacles=[{"center": (10.0, 10.0), "radius": R_OBS,
                                      "motion": "linear", "speed": 0.1, "heading_deg": 0.0}])
    scenario = load_scenario(path)
    physics = NavigationPhysics.from_xml_string(scene_xml(scenario))
    return scenario, physics


def _put(physics, centre):
    """The (moving) obstacle placed at ``centre``, at rest."""
    physics.place_obstacles(physics.obstacle_slots(np.array([0])), np.array([centre]),
                            np.zeros((1, 2)))


def sense(physics, centre):
    _put(physics, centre)
    physics.settle()
    ranges = physics.sector_ranges(LIMIT)
    return np.isfinite(ranges), ranges


def geometric(centre):
    return sector_vector_geometric(np.zeros(2), np.array([centre]), np.array([R_OBS]),
                                   R_ROBOT, SR)


def polar(bearing_deg, d):
    a = np.radians(bearing_deg)
    return np.array([d * np.cos(a), d * np.sin(a)])


def border_margin(centre, n_rays):
    """How far (deg) the obstacle's angular span edges are from any sector border."""
    d = np.linalg.norm(centre)
    theta = np.degrees(np.arctan2(centre[1], centre[0]))
    half = np.degrees(np.arcsin(R_OBS / d))
    edges = np.array([theta - half, theta + half])
    return np.min(np.abs((edges + 15.0) % 30.0 - 15.0)) - 30.0 / (2 * n_rays)


def test_rangefinder_equals_geometric_away_from_borders(sensor_physics):
    scenario, physics = sensor_physics
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(300):
        bearing = rng.uniform(0, 360)
        # whole visible span within range: tangent length sqrt(d^2 - r^2) <= r_MR + SR
        d = rng.uniform(0.62, np.sqrt(LIMIT**2 + R_OBS**2) - 1e-3)
        centre = polar(bearing, d)
        if border_margin(centre, scenario.rays_per_sector) <= 0.05:
            continue
        vs_rf, ranges = sense(physics, centre)
        vs_geo, geo_ranges = geometric(centre)
        assert vs_rf.tolist() == vs_geo.tolist(), (bearing, d)
        # the nearest ray of a sector is never nearer than the nearest surface point
        assert (ranges[vs_rf] >= geo_ranges[vs_rf] - 1e-6).all()
        compared += 1
    assert compared > 150


def test_obstacle_inside_a_sector_within_sr_is_never_missed(sensor_physics):
    scenario, physics = sensor_physics
    rng = np.random.default_rng(1)
    for _ in range(300):
        bearing = rng.uniform(0, 360)
        surface = rng.uniform(0.01, SR - 1e-3)  # surface-to-surface distance < SR
        centre = polar(bearing, R_ROBOT + R_OBS + surface)
        vs_rf, _ = sense(physics, centre)
        sector = int(bearing // 30) % 12
        assert vs_rf[sector], (bearing, surface)


def test_far_obstacle_edge_is_where_the_two_differ(sensor_physics):
    # Beyond the tangent distance the range limit trims the span the rays can see,
    # while the paper's eq. 27 keeps the whole asin(r/d) span: the geometric sensor
    # marks a sector the rays cannot reach.
    scenario, physics = sensor_physics
    d = R_ROBOT + R_OBS + SR - 0.01  # just inside Q
    half = np.degrees(np.arcsin(R_OBS / d))
    centre = polar(30.0 + half - 2.0, d)  # span reaches 2 deg under the 30 deg border
    vs_rf, _ = sense(physics, centre)
    vs_geo, _ = geometric(centre)
    assert vs_geo[0] and not vs_rf[0]
    assert vs_rf[1] and vs_geo[1]


def test_sector_border_within_half_a_ray_spacing(sensor_physics):
    # The first ray of a sector lies half a ray spacing (30 / 2N deg) inside it. A span
    # whose edge crosses a border by less than that is seen by eq. 27 and missed by the
    # rays; once it crosses past the first ray both agree.
    scenario, physics = sensor_physics
    n = scenario.rays_per_sector
    d = 0.9
    half = np.degrees(np.arcsin(R_OBS / d))
    spacing = 30.0 / n
    # upper edge 0.3 half-spacings past 30 deg: S2 (index 1) by eq. 27, not by the rays
    slightly_over = polar(30.0 - half + 0.3 * spacing / 2, d)
    vs_rf, _ = sense(physics, slightly_over)
    vs_geo, _ = geometric(slightly_over)
    assert vs_geo[1] and not vs_rf[1]
    assert vs_rf[0] and vs_geo[0]
    # upper edge 1.5 spacings past 30 deg: the first ray of S2 hits
    well_over = polar(30.0 - half + 1.5 * spacing, d)
    vs_rf, _ = sense(physics, well_over)
    vs_geo, _ = geometric(well_over)
    assert vs_geo[1] and vs_rf[1]
    assert vs_rf.tolist() == vs_geo.tolist()


def _readings_by_rule(physics, limit):
    """The readings from MuJoCo's raw rangefinder values by the documented rule: a value at
    or beyond the cutoff is no hit (-1); each sector's nearest hit closer than ``limit``."""
    raw = np.array(physics.data.sensordata).reshape(12, -1)
    rays = np.where(raw >= physics.max_range, -1.0, raw)
    hits = np.where((rays >= 0.0) & (rays < limit), rays, np.inf)
    return rays, hits.min(axis=1)


def test_the_one_call_reading_is_the_readings_and_their_nearest_hits(sensor_physics,
                                                                      dynamic_scenario):
    # rays_and_nearest (what the task reads each tick), ray_ranges and sector_ranges
    # follow the cutoff rule on MuJoCo's own values: hits, misses, obstacles at the edge.
    from sim.episode import make_environment
    from sim.physics import nearest_per_sector

    _, physics = sensor_physics
    for centre in (polar(10.0, 0.9), polar(95.0, 1.05), polar(200.0, 2.5), polar(0.0, 50.0)):
        _put(physics, centre)
        physics.settle()
        want_rays, want_nearest = _readings_by_rule(physics, LIMIT)
        rays, nearest = physics.rays_and_nearest(LIMIT)
        assert np.array_equal(rays, want_rays) and np.array_equal(physics.ray_ranges(), want_rays)
        assert np.array_equal(nearest, want_nearest)
        assert np.array_equal(physics.sector_ranges(LIMIT), want_nearest)
        assert np.array_equal(nearest_per_sector(want_rays, LIMIT), want_nearest)
    env, task = make_environment(dynamic_scenario)
    env.reset()
    for _ in range(40):
        env.step(np.array([0.3, 0.25]))
        want_rays, want_nearest = _readings_by_rule(env.physics, task.detect_limit)
        rays, nearest = env.physics.rays_and_nearest(task.detect_limit)
        assert np.array_equal(rays, want_rays) and (want_rays == -1.0).any()
        assert np.array_equal(nearest, want_nearest)


def test_nearest_hit_per_sector_counts_hits_closer_than_the_limit_only():
    # -1 is no hit; a reading at the limit is not within it; a reading of 0 (touching) is.
    from sim.physics import nearest_per_sector

    rays = np.full((12, 3), -1.0)
    rays[0] = [1.5, 0.9, 1.2]
    rays[1] = [LIMIT, -1.0, LIMIT + 0.1]
    rays[2] = [0.0, 0.4, -1.0]
    out = nearest_per_sector(rays, LIMIT)
    assert out[0] == 0.9 and out[1] == np.inf and out[2] == 0.0
    assert np.all(np.isinf(out[3:]))
