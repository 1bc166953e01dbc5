"""Scenario files: validation (CONTRACT.md section 1) and the motion laws."""

import math

import numpy as np
import pytest

from world.scenario import ScenarioError, load_scenario

BASE = '''name = "t"
[robot]
start = [1.0, 1.0]
goal = [9.0, 9.0]
radius = 0.3
'''


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD = [
    ("not toml", "name = = 3\n", "not valid TOML"),
    ("missing name", BASE.replace('name = "t"\n', ""), "name: required key is missing"),
    ("bad name", BASE.replace('"t"', '"Bad Name"'), "name:"),
    ("missing robot", 'name = "t"\n', "robot: required table is missing"),
    ("missing start", BASE.replace("start = [1.0, 1.0]\n", ""), "robot.start: required"),
    ("unknown top key", BASE + "colour = 1\n", "colour: unknown key"),
    ("unknown robot key", BASE + "wheels = 3\n", "robot.wheels: unknown key"),
    ("wrong type", BASE.replace("radius = 0.3", 'radius = "big"'), "robot.radius: must be a number"),
    ("bool as number", BASE.replace("radius = 0.3", "radius = true"), "robot.radius: must be a number"),
    ("short vector", BASE.replace("[1.0, 1.0]", "[1.0]"), "robot.start: must be an array of 2"),
    ("nan", BASE.replace("radius = 0.3", "radius = nan"), "robot.radius: must be finite"),
    ("inf start", BASE.replace("[1.0, 1.0]", "[inf, 1.0]"), "robot.start: must be finite"),
    ("zero radius", BASE.replace("radius = 0.3", "radius = 0.0"), "robot.radius: must be > 0"),
    ("start == goal", BASE.replace("[9.0, 9.0]", "[1.0, 1.0]"), "robot.goal: equals robot.start"),
    ("negative obstacle radius", BASE + "[[obstacles]]\ncenter = [5.0, 5.0]\nradius = -1.0\n",
     "obstacles[0].radius: must be > 0"),
    ("negative speed", BASE + '[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\nmotion = "linear"\n'
     "speed = -0.1\nheading_deg = 0.0\n", "obstacles[0].speed: must be >= 0"),
    ("unknown motion", BASE + '[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\nmotion = "zigzag"\n',
     "obstacles[0].motion: unknown motion"),
    ("degenerate orbit", BASE + '[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\nmotion = "circular"\n'
     "speed = 0.1\norbit_center = [5.0, 5.0]\n", "obstacles[0].orbit_center: equals center"),
    ("start inside obstacle", BASE + "[[obstacles]]\ncenter = [1.2, 1.0]\nradius = 0.3\n",
     "robot.start: robot at start touches obstacles[0]"),
    ("goal touching obstacle", BASE + "[[obstacles]]\ncenter = [9.6, 9.0]\nradius = 0.3\n",
     "robot.goal: robot at goal touches obstacles[0]"),
    ("unknown obstacle key", BASE + "[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\nweight = 2\n",
     "obstacles[0].weight: unknown key"),
    ("mass on static", BASE + "[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\nmass = 2\n",
     "obstacles[0].mass: not used by motion 'static'"),
    ("heading on static", BASE + "[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\nheading_deg = 3\n",
     "obstacles[0].heading_deg: not used by motion 'static'"),
    ("linear without heading", BASE + '[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.3\n'
     'motion = "linear"\nspeed = 0.1\n', "obstacles[0].heading_deg: required key is missing"),
    ("unknown planner", BASE + '[planner]\nalgorithm = "astar"\n', "planner.algorithm: unknown planner"),
    ("unknown planner key", BASE + "[planner]\nfoo = 1\n", "planner.foo: unknown key"),
    ("bad w1", BASE + "[planner]\nw1 = 0.9\n", "planner.w1"),
    ("timestep too big", BASE + "[sim]\ntimestep = 0.02\n", "sim.timestep: must be <= 0.01"),
    ("rays zero", BASE + "[sensing]\nrays_per_sector = 0\n", "sensing.rays_per_sector: must be >= 1"),
    ("obstacles not array", BASE.replace('name = "t"', 'name = "t"\nobstacles = 3'),
     "obstacles: must be an array"),
    ("huge sensing latency", BASE + "[sensing]\nlatency = 1e308\n", "sensing.latency: must be <= 10"),
    ("huge planner latency", BASE + "[planner]\nlatency = 1e308\n", "planner.latency: must be <= 10"),
]


@pytest.mark.parametrize("label, text, message", BAD, ids=[b[0] for b in BAD])
def test_invalid_scenarios_are_rejected_naming_the_key(tmp_path, label, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(str(path) + ": ")
    assert message in text
    assert "\n" not in text


def test_binary_junk_and_missing_file(tmp_path):
    junk = tmp_path / "junk.toml"
    junk.write_bytes(bytes(range(256)))
    with pytest.raises(ScenarioError, match="not a TOML file|not valid TOML"):
        load_scenario(junk)
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "absent.toml")


def test_defaults(tmp_path):
    s = load_scenario(write(tmp_path, BASE))
    assert s.max_speed == 0.5 and s.goal_tolerance == 0.05 and s.sensing_range == 0.8
    assert s.planner.iterations == 5 and s.planner.particles == 5 and s.planner.bats == 5
    assert (s.planner.c1, s.planner.c2) == (2.0, 2.0)
    assert (s.planner.f_min, s.planner.f_max, s.planner.sigma) == (0.0, 10.0, 0.3)
    assert s.planner.algorithm == "pso-mfb" and s.seed == 0


def test_linear_motion_law(tmp_path):
    s = load_scenario(write(tmp_path, BASE + '[[obstacles]]\ncenter = [7.5, 2.1]\nradius = 0.3\n'
                            'motion = "linear"\nspeed = 0.16\nheading_deg = 70.0\n'))
    p = s.motion.positions(10.0)[0]
    h = math.radians(70.0)
    assert p == pytest.approx([7.5 + 1.6 * math.cos(h), 2.1 + 1.6 * math.sin(h)])
    assert s.motion.velocities(3.0)[0] == pytest.approx([0.16 * math.cos(h), 0.16 * math.sin(h)])


@pytest.mark.parametrize("clockwise, sign", [(False, 1.0), (True, -1.0)])
def test_circular_motion_law(tmp_path, clockwise, sign):
    text = (BASE + '[[obstacles]]\ncenter = [6.0, 5.0]\nradius = 0.3\nmotion = "circular"\n'
            f"speed = 0.15\norbit_center = [5.0, 5.0]\nclockwise = {str(clockwise).lower()}\n")
    s = load_scenario(write(tmp_path, text))
    t = 2.0
    a = sign * 0.15 / 1.0 * t
    assert s.motion.positions(t)[0] == pytest.approx([5 + math.cos(a), 5 + math.sin(a)])
    # stays on its orbit, moving at the stated speed
    ts = np.linspace(0, 40, 9)
    r = [np.linalg.norm(s.motion.positions(x)[0] - [5, 5]) for x in ts]
    assert r == pytest.approx([1.0] * len(ts))
    assert np.linalg.norm(s.motion.velocities(7.0)[0]) == pytest.approx(0.15)


def test_paper_scenes_match_tables(static_scenario, dynamic_scenario):
    assert static_scenario.robot_radius == 0.5
    assert static_scenario.motion.center0.tolist() == [[2, 2.3], [5, 4], [8, 2], [7.7, 7], [3, 8.3]]
    assert static_scenario.motion.radii.tolist() == [0.5, 0.8, 1.2, 1.0, 0.7]
    assert dynamic_scenario.robot_radius == 0.3
    assert dynamic_scenario.motion.orbit_radius[2:].tolist() == [1.0, 1.0, 2.5, 2.5]
    assert dynamic_scenario.motion.moving.all()


def test_motion_laws_at_many_times_are_those_at_each_time(dynamic_scenario):
    # the task places the obstacles a control period at a time (track); the trajectory
    # must be the very one of placing them step by step (positions), to the bit
    motion = dynamic_scenario.motion
    assert motion.circular.any() and motion.linear.any()
    steps = 1234 + np.arange(10)
    many = motion.track(steps * dynamic_scenario.timestep)
    for k, row in zip(steps, many, strict=True):
        assert np.array_equal(row, motion.positions(k * dynamic_scenario.timestep))


# ------------------------------------------------ hostile values: huge integers, deep nesting

HUGE = 10**400  # a TOML integer (unbounded) beyond a float's range
#: A valid obstacle of each motion, so that the key under test is the only bad one.
OBSTACLE = {"static": {"center": [5.0, 5.0], "radius": 0.3},
            "linear": {"center": [5.0, 5.0], "radius": 0.3, "motion": "linear",
                       "speed": 0.1, "heading_deg": 0.0},
            "circular": {"center": [5.0, 5.0], "radius": 0.3, "motion": "circular",
                         "speed": 0.1, "orbit_center": [6.0, 5.0]},
            "waypoints": {"center": [5.0, 5.0], "radius": 0.3, "motion": "waypoints",
                          "speed": 0.1, "waypoints": [[6.0, 5.0]], "mode": "once"},
            "bounce": {"center": [5.0, 5.0], "radius": 0.3, "motion": "bounce",
                       "speed": 0.1, "heading_deg": 0.0},
            "random-walk": {"center": [5.0, 5.0], "radius": 0.3, "motion": "random-walk",
                            "speed": 0.1, "heading_deg": 0.0, "turn_std_deg": 30.0},
            "pedestrian": {"center": [5.0, 5.0], "radius": 0.3, "motion": "pedestrian",
                           "speed": 1.0, "goals": [[6.0, 5.0]], "mass": 70.0}}


def _toml(value):
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)  # int (any size) or float


def _every_key():
    """(table, key) of every key the loader accepts, from its own key tables."""
    from psomfb.params import PlannerParams
    from world import scenario as sc

    keys = [("", k) for k in sorted(sc._TOP)]
    for table, allowed in (("robot", sc._ROBOT), ("sensing", sc._SENSING),
                           ("perception", sc._PERCEPTION), ("sim", sc._SIM),
                           ("dynamics", sc._DYNAMICS), ("arena", {"bounds"}),
                           ("planner", set(PlannerParams.field_types()) | {"seed", "latency"})):
        keys += [(table, k) for k in sorted(allowed)]
    for motion, allowed in sc._OBSTACLE_KEYS.items():
        keys += [(f"obstacles:{motion}", k) for k in sorted(allowed)]
    return keys


def _document(table, key, value):
    tables = {"robot": {"start": [1.0, 1.0], "goal": [9.0, 9.0], "radius": 0.3}}
    top = {"name": "t"}
    obstacles = []
    if table == "":
        top[key] = value
    elif table.startswith("obstacles:"):
        obstacles.append({**OBSTACLE[table.split(":")[1]], key: value})
    else:
        tables.setdefault(table, {})[key] = value
    lines = [f"{k} = {_toml(v)}" for k, v in top.items()]
    for name, body in tables.items():
        if table == "" and key == name:
            continue  # the table itself is the value under test
        lines += [f"[{name}]"] + [f"{k} = {_toml(v)}" for k, v in body.items()]
    for o in obstacles:
        lines += ["[[obstacles]]"] + [f"{k} = {_toml(v)}" for k, v in o.items()]
    return "\n".join(lines) + "\n"


KEYS = _every_key()


def test_the_key_list_covers_every_table():
    assert len(KEYS) > 75
    assert ("robot", "radius") in KEYS and ("obstacles:circular", "orbit_center") in KEYS
    assert ("planner", "c1") in KEYS and ("arena", "bounds") in KEYS


@pytest.mark.parametrize("table, key", KEYS, ids=[f"{t or 'top'}.{k}" for t, k in KEYS])
def test_an_integer_beyond_a_float_is_an_error_naming_the_key(tmp_path, table, key):
    """Every key, as a scalar and as each item of an array: one line naming the key."""
    name = ("obstacles[0]." if table.startswith("obstacles:") else
            f"{table}." if table else "") + key
    for value in (HUGE, -HUGE, [HUGE, 1.0], [1.0, -HUGE], [1.0, 2.0, 3.0, HUGE]):
        path = write(tmp_path, _document(table, key, value))
        with pytest.raises(ScenarioError) as info:
            load_scenario(path)
        text = str(info.value)
        assert text.startswith((f"{path}: {name}: ", f"{path}: {name}[")), text
        assert "\n" not in text and len(text) < 300  # not the 400 digits


@pytest.mark.parametrize("where, key", [("x = {}", "x"), ("[robot]\nstart = {}", "robot.start"),
                                        ("[[obstacles]]\nradius = {}", "obstacles[0].radius")])
@pytest.mark.parametrize("open_, close", [("[", "]"), ("{a = ", "}")], ids=["arrays", "tables"])
def test_values_nested_500_deep_are_an_error_naming_the_key(tmp_path, where, key, open_, close):
    text = 'name = "t"\n# a comment [[[[ and a string: s = "{{{{"\n' + where.format(
        open_ * 500 + "1" + close * 500) + "\n"
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value).startswith(f"{path}: {key}: arrays or inline tables nested 500 deep")


def test_an_integer_too_long_for_python_is_an_error_naming_the_key(tmp_path):
    # beyond sys.get_int_max_str_digits (4300), tomllib raises a plain ValueError
    path = write(tmp_path, BASE.replace("radius = 0.3", "radius = 1" + "0" * 5000))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value).startswith(f"{path}: robot.radius: an integer of 5001 digits")


def test_a_seed_is_a_64_bit_signed_integer_in_the_file_and_the_override(tmp_path):
    """[0, 2**63 - 1]: TOML's integers, and the recording stores the seed as an int64."""
    from world.scenario import MAX_SEED

    assert MAX_SEED == 2**63 - 1
    path = write(tmp_path, BASE + f"[planner]\nseed = {MAX_SEED}\n")
    scenario = load_scenario(path)
    assert scenario.seed == MAX_SEED and scenario.with_planner(seed=MAX_SEED).seed == MAX_SEED
    with pytest.raises(ScenarioError, match="planner.seed: must be <="):
        load_scenario(write(tmp_path, BASE + f"[planner]\nseed = {MAX_SEED + 1}\n"))
    for bad in (MAX_SEED + 1, 2**64, -1):
        with pytest.raises(ValueError, match=r"seed: must be in \[0, 2\*\*63 - 1\]"):
            scenario.with_planner(seed=bad)


def test_overrides_of_unknown_names_are_refused(tmp_path):
    scenario = load_scenario(write(tmp_path, BASE))
    for kw, message in (({"algorithm": "astar"}, "planner: unknown planner 'astar'"),
                        ({"perception": "bogus"}, "perception: unknown perception 'bogus'"),
                        ({"profile": "rough"}, "profile: unknown profile 'rough'")):
        with pytest.raises(ValueError, match=message):
            scenario.with_planner(**kw)
    assert scenario.with_planner(algorithm="mfb", perception="none",
                                 profile="realistic").perception == "none"


# ------------------------------------------ section 9: the new laws, world_seed, pose noise

ARENA = "[arena]\nbounds = [0.0, 0.0, 12.0, 12.0]\n"


def obstacle(**keys):
    return "[[obstacles]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in keys.items())


PATROL = {"center": [5.0, 5.0], "radius": 0.3, "motion": "waypoints", "speed": 0.5,
          "waypoints": [[7.0, 5.0], [7.0, 7.0]]}
BOUNCER = {"center": [5.0, 5.0], "radius": 0.3, "motion": "bounce", "speed": 0.5,
           "heading_deg": 10.0}
WALKER = {"center": [5.0, 5.0], "radius": 0.3, "motion": "random-walk", "speed": 0.5}
PERSON = {"center": [3.0, 3.0], "radius": 0.3, "motion": "pedestrian", "speed": 1.2,
          "goals": [[10.0, 2.0], [2.0, 10.0]]}

BAD_SECTION9 = [
    ("waypoints missing", ARENA + obstacle(**{k: v for k, v in PATROL.items() if k != "waypoints"}),
     "obstacles[0].waypoints: required key is missing"),
    ("waypoints empty", obstacle(**{**PATROL, "waypoints": []}),
     "obstacles[0].waypoints: must be an array of 1 to 1000 [x, y] points"),
    ("waypoints not an array", obstacle(**{**PATROL, "waypoints": 3.0}),
     "obstacles[0].waypoints: must be an array of 1 to 1000"),
    ("waypoint not a pair", obstacle(**{**PATROL, "waypoints": [[7.0, 5.0], [7.0]]}),
     "obstacles[0].waypoints[1]: must be an array of 2 numbers"),
    ("waypoint a string", obstacle(**{**PATROL, "waypoints": [[7.0, "x"]]}),
     "obstacles[0].waypoints[0]: must be an array of 2 numbers"),
    ("waypoint nan", obstacle(**{**PATROL, "waypoints": [[7.0, math.nan]]}),
     "obstacles[0].waypoints[0]: must be finite"),
    ("waypoint too far", obstacle(**{**PATROL, "waypoints": [[7.0, 2e4]]}),
     "obstacles[0].waypoints[0]: coordinates must be within +-10000 m"),
    ("too many waypoints", obstacle(**{**PATROL, "waypoints": [[7.0, 5.0]] * 1001}),
     "obstacles[0].waypoints: must be an array of 1 to 1000"),
    ("unknown mode", obstacle(**{**PATROL, "mode": "zigzag"}),
     "obstacles[0].mode: unknown mode 'zigzag' (choose from loop, pingpong, once)"),
    ("mode not a string", obstacle(**{**PATROL, "mode": 1}), "obstacles[0].mode: must be a string"),
    ("waypoints without speed", obstacle(**{k: v for k, v in PATROL.items() if k != "speed"}),
     "obstacles[0].speed: required key is missing"),
    ("heading on waypoints", obstacle(**{**PATROL, "heading_deg": 3.0}),
     "obstacles[0].heading_deg: not used by motion 'waypoints'"),
    ("mode on bounce", ARENA + obstacle(**{**BOUNCER, "mode": "loop"}),
     "obstacles[0].mode: not used by motion 'bounce'"),
    ("bounce without heading", ARENA + obstacle(**{k: v for k, v in BOUNCER.items()
                                                   if k != "heading_deg"}),
     "obstacles[0].heading_deg: required key is missing"),
    ("bounce without arena", obstacle(**BOUNCER),
     "obstacles[0].motion: 'bounce' needs [arena] bounds"),
    ("walk without arena", obstacle(**WALKER),
     "obstacles[0].motion: 'random-walk' needs [arena] bounds"),
    ("pedestrian without arena", obstacle(**PERSON),
     "obstacles[0].motion: 'pedestrian' needs [arena] bounds"),
    ("bounce circle across a wall", ARENA + obstacle(**{**BOUNCER, "center": [11.8, 5.0]}),
     "obstacles[0].center: a bounce obstacle's circle must lie inside arena.bounds at t = 0"),
    ("walk outside", ARENA + obstacle(**{**WALKER, "center": [5.0, -3.0]}),
     "obstacles[0].center: a random-walk obstacle's circle must lie inside arena.bounds"),
    ("bounce wider than the arena", BASE.replace("[1.0, 1.0]", "[1.0, 0.5]").replace(
        "[9.0, 9.0]", "[11.0, 0.5]") + "[arena]\nbounds = [0.0, 0.0, 12.0, 1.0]\n"
     + obstacle(**{**BOUNCER, "center": [5.0, 0.5], "radius": 0.5}),
     "obstacles[0].radius: a bounce obstacle's diameter 1 must be smaller than the arena"),
    ("turn_std negative", ARENA + obstacle(**{**WALKER, "turn_std_deg": -1.0}),
     "obstacles[0].turn_std_deg: must be >= 0"),
    ("turn_std huge", ARENA + obstacle(**{**WALKER, "turn_std_deg": 3601.0}),
     "obstacles[0].turn_std_deg: must be <= 3600"),
    ("turn_std a string", ARENA + obstacle(**{**WALKER, "turn_std_deg": "fast"}),
     "obstacles[0].turn_std_deg: must be a number"),
    ("turn_std on bounce", ARENA + obstacle(**{**BOUNCER, "turn_std_deg": 3.0}),
     "obstacles[0].turn_std_deg: not used by motion 'bounce'"),
    ("pedestrian speed zero", ARENA + obstacle(**{**PERSON, "speed": 0.0}),
     "obstacles[0].speed: must be > 0"),
    ("pedestrian too fast", ARENA + obstacle(**{**PERSON, "speed": 3.5}),
     "obstacles[0].speed: must be <= 3"),
    ("pedestrian without goals", ARENA + obstacle(**{k: v for k, v in PERSON.items()
                                                     if k != "goals"}),
     "obstacles[0].goals: required key is missing"),
    ("goals empty", ARENA + obstacle(**{**PERSON, "goals": []}),
     "obstacles[0].goals: must be an array of 1 to 1000 [x, y] points"),
    ("goal outside the arena", ARENA + obstacle(**{**PERSON, "goals": [[10.0, 2.0], [2.0, 13.0]]}),
     "obstacles[0].goals[1]: lies outside arena.bounds"),
    ("pedestrian outside the arena", ARENA + obstacle(**{**PERSON, "center": [12.5, 5.0]}),
     "obstacles[0].center: lies outside arena.bounds"),
    ("mass too small", ARENA + obstacle(**{**PERSON, "mass": 0.5}), "obstacles[0].mass: must be >= 1"),
    ("mass too big", ARENA + obstacle(**{**PERSON, "mass": 501.0}), "obstacles[0].mass: must be <= 500"),
    ("mass a boolean", ARENA + obstacle(**{**PERSON, "mass": True}),
     "obstacles[0].mass: must be a number, not a boolean"),
    ("heading on pedestrian", ARENA + obstacle(**{**PERSON, "heading_deg": 0.0}),
     "obstacles[0].heading_deg: not used by motion 'pedestrian'"),
    ("mass on bounce", ARENA + obstacle(**{**BOUNCER, "mass": 70.0}),
     "obstacles[0].mass: not used by motion 'bounce'"),
    ("world_seed negative", "[sim]\nworld_seed = -1\n", "sim.world_seed: must be >= 0"),
    ("world_seed too big", f"[sim]\nworld_seed = {2**63}\n", "sim.world_seed: must be <="),
    ("world_seed a float", "[sim]\nworld_seed = 1.5\n", "sim.world_seed: must be an integer"),
    ("pedestrian inside another obstacle", ARENA + obstacle(center=[3.2, 3.0], radius=0.4)
     + obstacle(**PERSON), "obstacles[1].center: the pedestrian overlaps obstacles[0] at t = 0"),
    ("pedestrian goal inside a static obstacle", ARENA + obstacle(**PERSON)
     + obstacle(center=[2.0, 10.2], radius=0.5),
     "obstacles[0].goals[1]: a pedestrian there would overlap obstacles[1]"),
    ("pose_noise negative", "[sensing]\npose_noise = -0.01\n", "sensing.pose_noise: must be >= 0"),
    ("pose_noise above 1 m", "[sensing]\npose_noise = 1.5\n", "sensing.pose_noise: must be <= 1"),
    ("pose_noise a string", '[sensing]\npose_noise = "2 cm"\n', "sensing.pose_noise: must be a number"),
    ("pose_noise_time zero", "[sensing]\npose_noise_time = 0.0\n",
     "sensing.pose_noise_time: must be > 0"),
    ("pose_noise_time huge", "[sensing]\npose_noise_time = 1001.0\n",
     "sensing.pose_noise_time: must be <= 1000"),
    ("pose_noise_time inf", "[sensing]\npose_noise_time = inf\n",
     "sensing.pose_noise_time: must be finite"),
]


@pytest.mark.parametrize("label, body, message", BAD_SECTION9, ids=[b[0] for b in BAD_SECTION9])
def test_invalid_section9_keys_are_rejected_naming_the_key(tmp_path, label, body, message):
    document = body if body.startswith(BASE[:9]) else BASE + body
    path = write(tmp_path, document)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: {message}"), text
    assert "\n" not in text


def test_section9_keys_load_with_their_defaults(tmp_path):
    text = (BASE + ARENA + "[sim]\nworld_seed = 123456789012\n" + obstacle(**PATROL)
            + obstacle(**BOUNCER) + obstacle(**WALKER) + obstacle(**PERSON))
    s = load_scenario(write(tmp_path, text))
    patrol, bouncer, walker, person = s.obstacles
    assert patrol.waypoints == ((7.0, 5.0), (7.0, 7.0)) and patrol.mode == "loop"
    assert bouncer.heading_deg == 10.0
    assert (walker.heading_deg, walker.turn_std_deg) == (0.0, 30.0)
    assert person.goals == ((10.0, 2.0), (2.0, 10.0)) and person.mass == 70.0
    assert person.speed == 1.2
    assert s.world_seed == 123456789012
    assert s.with_planner(seed=4).world_seed == 123456789012
    assert s.with_realism("realistic", {}).world_seed == 123456789012
    assert s.motion.kinematic.tolist() == [True, True, True, False]
    assert s.motion.closed_form.tolist() == [True, True, False, False]
    # the loop patrol 5 m into its 6.828 m round: (5, 5) -> (7, 5) -> (7, 7) -> (5, 5),
    # 2 + 2 m, then 1 m back along the diagonal from (7, 7)
    back = 1.0 / math.sqrt(2.0)
    assert s.motion.positions(10.0)[0] == pytest.approx((7.0 - back, 7.0 - back))
    assert load_scenario(write(tmp_path, BASE)).world_seed == 0


def test_the_world_seed_seeds_the_walks_and_nothing_else(tmp_path):
    times = np.arange(0, 2000) * 0.005
    walks = {}
    for seed in (0, 0, 1):
        text = (BASE + ARENA + f"[sim]\nworld_seed = {seed}\n" + obstacle(**PATROL)
                + obstacle(**WALKER))
        walks.setdefault(seed, []).append(load_scenario(write(tmp_path, text)).motion.track(times))
    assert np.array_equal(walks[0][0], walks[0][1])
    assert np.abs(walks[0][0][:, 1] - walks[1][0][:, 1]).max() > 0.05  # the walk differs
    assert np.array_equal(walks[0][0][:, 0], walks[1][0][:, 0])  # the patrol does not


def test_pose_noise_keys_the_profile_and_the_override(tmp_path):
    ideal = load_scenario(write(tmp_path, BASE))
    assert (ideal.realism.pose_noise, ideal.realism.pose_noise_time) == (0.0, 2.0)
    realistic = ideal.with_planner(profile="realistic")
    assert (realistic.realism.pose_noise, realistic.realism.pose_noise_time) == (0.02, 2.0)
    s = load_scenario(write(tmp_path, BASE + "[sensing]\npose_noise = 0.05\n"
                                          "pose_noise_time = 0.5\n"))
    assert (s.realism.pose_noise, s.realism.pose_noise_time) == (0.05, 0.5)
    explicit = write(tmp_path, 'profile = "realistic"\n' + BASE + "[sensing]\npose_noise = 0.0\n")
    s = load_scenario(explicit)
    assert s.realism.pose_noise == 0.0 and s.realism.noise_std == 0.01  # the key wins
    assert s.with_planner(profile="ideal").realism.pose_noise == 0.0
