"""dm-control suite invariants for every (domain, task) of hdca_mj.suite (after suite_test.py)."""
import numpy as np
import pytest
from dm_control.rl import control

from hdca_mj import suite
from hdca_mj.suite import task

TASKS = list(suite.ALL_TASKS)
# All object types that must be named (dm_control/suite/suite_test.py).
OBJECT_TYPES = [("body", "nbody"), ("joint", "njnt"), ("geom", "ngeom"), ("site", "nsite"),
                ("camera", "ncam"), ("light", "nlight"), ("mesh", "nmesh"),
                ("hfield", "nhfield"), ("texture", "ntex"), ("material", "nmat"),
                ("equality", "neq"), ("tendon", "ntendon"), ("actuator", "nu"),
                ("sensor", "nsensor"), ("numeric", "nnumeric"), ("text", "ntext"),
                ("tuple", "ntuple")]


def uniform_random_policy(action_spec, seed=None):
    rng = np.random.RandomState(seed)

    def policy(time_step):
        del time_step
        return rng.uniform(action_spec.minimum, action_spec.maximum)
    return policy


def step_environment(env, policy, num_episodes=2, max_steps_per_episode=10):
    for _ in range(num_episodes):
        time_step = env.reset()
        yield time_step
        for _ in range(max_steps_per_episode):
            if time_step.last():
                break
            time_step = env.step(policy(time_step))
            yield time_step


def make_trajectory(domain, task, seed, task_kwargs=None, **kwargs):
    env = suite.load(domain, task, task_kwargs=dict(task_kwargs or {}, random=seed))
    return step_environment(env, uniform_random_policy(env.action_spec(), seed), **kwargs)


def test_constants():
    assert ("courier", "errands") in suite.ALL_TASKS
    assert len(suite.ALL_TASKS) == sum(len(t) for t in suite.TASKS_BY_DOMAIN.values())


@pytest.mark.parametrize("domain,task", TASKS)
def test_components_have_names(domain, task):
    model = suite.load(domain, task, task_kwargs={"n_robots": 3}).physics.model
    for object_type, size_field in OBJECT_TYPES:
        for idx in range(getattr(model, size_field)):
            assert model.id2name(idx, object_type) != "", f"unnamed {object_type} {idx}"


@pytest.mark.parametrize("domain,task", TASKS)
def test_model_has_at_least_2_cameras(domain, task):
    assert suite.load(domain, task).physics.model.ncam >= 2


@pytest.mark.parametrize("domain,task", TASKS)
@pytest.mark.parametrize("n_robots", [1, 3])
def test_task_conforms_to_spec(domain, task, n_robots):
    # dm-control's suite_test wants benchmarking actions in [-1, 1]; this task's default actions
    # are physical (wheel rad/s, service flag), so it is not tagged "benchmarking" and its
    # normalized_actions option is checked in test_normalized_actions_*.
    assert (domain, task) not in suite.BENCHMARKING
    env = suite.load(domain, task, task_kwargs={"n_robots": n_robots})
    observation_spec = env.observation_spec()
    action_spec = env.action_spec()
    assert action_spec.shape == (3 * n_robots,)
    assert len(action_spec.name.split(",")) == 3 * n_robots
    np.testing.assert_array_equal(action_spec.minimum, np.tile([-30.0, -30.0, 0.0], n_robots))
    np.testing.assert_array_equal(action_spec.maximum, np.tile([30.0, 30.0, 1.0], n_robots))
    for time_step in step_environment(env, uniform_random_policy(action_spec, 0)):
        obs = dict(time_step.observation)
        for name, spec in observation_spec.items():
            arr = obs.pop(name)
            assert arr.shape == spec.shape and arr.dtype == spec.dtype, name
            assert np.all(np.isfinite(arr)), name
        assert not obs, f"observations not in the spec: {list(obs)}"
        if time_step.first():
            assert time_step.reward is None and time_step.discount is None
        else:
            assert isinstance(time_step.reward, float) and 0.0 <= time_step.reward <= 1.0
            assert isinstance(time_step.discount, float) and 0.0 <= time_step.discount <= 1.0


@pytest.mark.parametrize("domain,task", TASKS)
def test_observation_layout(domain, task):
    n = 3
    env = suite.load(domain, task, task_kwargs={"n_robots": n, "start": "I00", "start_yaw": 0.0})
    shapes = {k: v.shape for k, v in env.observation_spec().items()}
    assert list(shapes) == ["pose", "wheel_speed", "target_offset", "obstacle_offset",
                            "free_distance", "serviced", "errands_done", "carrying",
                            "courier_seen", "courier_offset", "courier_heading",
                            "courier_velocity", "target_busy", "time"]
    assert shapes == {"pose": (n, 3), "wheel_speed": (n, 2), "target_offset": (n, 5, 2),
                      "obstacle_offset": (n, 6, 2), "free_distance": (n, 2),
                      "serviced": (n, 5), "errands_done": (n, 4), "carrying": (n, 4),
                      "courier_seen": (n, n - 1), "courier_offset": (n, n - 1, 2),
                      "courier_heading": (n, n - 1), "courier_velocity": (n, n - 1, 2),
                      "target_busy": (n, 5), "time": (1,)}
    one = suite.load(domain, task, task_kwargs={"start": "I00", "start_yaw": 0.0})
    assert list(one.observation_spec()) == ["pose", "wheel_speed", "target_offset",
                                            "obstacle_offset", "free_distance", "serviced",
                                            "errands_done", "carrying", "time"]
    obs = env.reset().observation
    # one start for three couriers: placed apart near it (I00 is the north-west corner:
    # east and south are hallway)
    np.testing.assert_allclose(obs["pose"], [[0.0, 18.0, 0.0], [0.8, 18.0, 0.0],
                                             [0.0, 17.2, 0.0]], atol=1e-9)
    np.testing.assert_array_equal(obs["carrying"], [[1, 0, 0, 0]] * n)
    for _ in range(20):
        obs = env.step(np.tile([10.0, 10.0, 0.0], n)).observation
    # couriers 0 and 1, one behind the other along the hallway, drove east alike
    np.testing.assert_allclose(obs["pose"][1] - obs["pose"][0], [0.8, 0.0, 0.0], atol=1e-6)
    assert obs["pose"][0, 0] > 0.3
    assert obs["time"][0] == 20 * env.control_timestep()


@pytest.mark.parametrize("domain,task", TASKS)
def test_environment_is_deterministic(domain, task):
    for kwargs in ({}, {"n_robots": 3, "start": (6.0, 15.0), "start_yaw": 1.0}):
        t1 = make_trajectory(domain, task, 0, kwargs, max_steps_per_episode=30)
        t2 = make_trajectory(domain, task, 0, kwargs, max_steps_per_episode=30)
        for s1, s2 in zip(t1, t2):
            assert s1.step_type == s2.step_type
            assert s1.reward == s2.reward and s1.discount == s2.discount
            for key in s1.observation:
                np.testing.assert_array_equal(s1.observation[key], s2.observation[key], key)


@pytest.mark.parametrize("domain,task", TASKS)
def test_task_supports_environment_kwargs(domain, task):
    env = suite.load(domain, task, environment_kwargs=dict(flat_observation=True))
    assert set(env.observation_spec()) == {control.FLAT_OBSERVATION_KEY}
    env.reset()
    env.step(np.zeros(env.action_spec().shape))


@pytest.mark.parametrize("domain,task", TASKS)
@pytest.mark.parametrize("n_robots", [1, 3])
def test_observation_arrays_dont_share_memory(domain, task, n_robots):
    env = suite.load(domain, task, task_kwargs={"n_robots": n_robots})
    first = env.reset()
    second = env.step(np.zeros(env.action_spec().shape))
    third = env.step(np.zeros(env.action_spec().shape))
    physics_arrays = [env.physics.data.qpos, env.physics.data.qvel,
                      env.physics.data.sensordata, env.physics.data.ctrl]
    for name, first_array in first.observation.items():
        assert not np.may_share_memory(first_array, second.observation[name]), name
        assert not np.may_share_memory(second.observation[name], third.observation[name]), name
        for arr in physics_arrays:
            assert not np.may_share_memory(third.observation[name], arr), name


def test_n_robots_3_start_i00_steps():
    env = suite.load("courier", "errands", task_kwargs={"n_robots": 3, "start": "I00"})
    time_step = env.reset()
    policy = uniform_random_policy(env.action_spec(), 1)
    for _ in range(50):
        time_step = env.step(policy(time_step))
    assert time_step.observation["pose"].shape == (3, 3)
    assert env.physics.n_couriers() == 3


def test_termination_when_all_errands_done():
    env = suite.load("courier", "errands")
    env.reset()
    env.task._errands_done[:] = 1.0       # pylint: disable=protected-access
    env.task._all_done = True             # pylint: disable=protected-access
    ts = env.step(np.zeros(3))
    assert ts.last() and ts.discount == 0.0
    env = suite.load("courier", "errands", task_kwargs={"terminate_when_done": False})
    env.reset()
    env.task._all_done = True             # pylint: disable=protected-access
    assert env.step(np.zeros(3)).mid()


def test_time_limit_ends_with_discount_1():
    env = suite.load("courier", "errands", task_kwargs={"time_limit": 1.0})
    env.reset()
    steps = [env.step(np.zeros(3)) for _ in range(10)]
    assert steps[-1].last() and steps[-1].discount == 1.0
    assert not any(s.last() for s in steps[:-1])


@pytest.mark.parametrize("kwargs,field", [
    ({"start": "I44"}, "start"),
    ({"start": "I0"}, "start"),
    ({"start": (3.0, 3.0)}, "start"),          # inside block_21
    ({"start": (30.0, 0.0)}, "start"),         # outside the office
    ({"start": (0.0, -0.9)}, "start"),         # courier would overlap the south wall (y = -1)
    ({"start": (18.9, 9.0)}, "start"),         # ... the east wall (x = 19)
    ({"start": (0.9, 9.0)}, "start"),          # ... block_10 (x = 1)
    ({"start": (9.0, 6.8)}, "start"),          # on obstacle_0
    ({"start": (9.0, 6.5)}, "start"),          # overlapping obstacle_0 (south face y = 6.6)
    ({"start": (-1.1, 9.0)}, "start"),         # in the west wall
    ({"start": (1.0, 2.0, 3.0)}, "start"),
    ({"start": 5}, "start"),
    ({"n_robots": 0}, "n_robots"),
    ({"n_robots": 4}, "n_robots"),
    ({"n_robots": 1.5}, "n_robots"),
    ({"n_robots": True}, "n_robots"),
    ({"time_limit": 0}, "time_limit"),
    ({"time_limit": -1.0}, "time_limit"),
    ({"time_limit": float("inf")}, "time_limit"),
    ({"control_timestep": 0.0123}, "control_timestep"),
    ({"control_timestep": 0.0}, "control_timestep"),
    ({"control_timestep": 0.001}, "control_timestep"),
    ({"service_radius": 0.0}, "service_radius"),
    ({"start_yaw": float("nan")}, "start_yaw"),
    ({"terminate_when_done": "yes"}, "terminate_when_done"),
    ({"bogus": 1}, "bogus"),
])
def test_bad_values_raise(kwargs, field):
    with pytest.raises(ValueError, match=field) as info:
        suite.load("courier", "errands", task_kwargs=kwargs)
    message = str(info.value)
    assert "\n" not in message and "valid" in message


def test_bad_start_message():
    with pytest.raises(ValueError) as info:
        suite.load("courier", "errands", task_kwargs={"start": "I44"})
    assert str(info.value) == ("start 'I44': valid choices are I00..I33, 'random' or an (x, y) "
                               "point in a hallway of the office")


def test_good_values():
    env = suite.load("courier", "errands", task_kwargs={
        "start": (12.0, 7.0), "start_yaw": -1.0, "control_timestep": 0.02, "n_robots": 2,
        "service_radius": 0.5, "time_limit": 10})
    assert env.control_timestep() == pytest.approx(0.02)
    obs = env.reset().observation
    # Two couriers at one start are placed apart along the hallway (0.8 m; east is a block)
    np.testing.assert_allclose(obs["pose"], [[12.0, 7.0, -1.0], [12.0, 7.8, -1.0]], atol=1e-9)
    assert env.task.start_points == [(12.0, 7.0), (12.0, 7.8)]


# The courier's footprint (radius 0.21 m, wheels included) fits 1 cm off each face.
@pytest.mark.parametrize("start", [(0.0, -0.78), (18.78, 9.0), (0.0, 8.0), (9.0, 6.38),
                                   (11.62, 15.0), (9.0, -0.38), "I00", "I33"])
def test_good_starts_near_walls_and_obstacles(start):
    env = suite.load("courier", "errands", task_kwargs={"start": start})
    pose = env.reset().observation["pose"][0]
    expected = suite.courier.load_world().intersections[start] if isinstance(start, str) else start
    np.testing.assert_allclose(pose[:2], expected, atol=1e-9)


def _brute_obstacle_offsets(world_map, x, y, yaw, k=6):
    """The k nearest box points (courier frame), nearest first, from the plain office map."""
    offsets = []
    for box in world_map["obstacles"]:
        lo = np.subtract(box["center"], box["half_size"])
        hi = np.add(box["center"], box["half_size"])
        offsets.append(np.clip([x, y], lo, hi) - [x, y])
    offsets = np.array(offsets)
    order = np.argsort(np.hypot(*offsets.T), kind="stable")[:k]
    c, s = np.cos(yaw), np.sin(yaw)
    return offsets[order] @ np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("n_robots", [1, 3])
def test_observation_matches_the_physics_now(n_robots):
    """Every step's observation is the state after that step (not stale), entry by entry."""
    env = suite.load("courier", "errands", task_kwargs={      # 0.6 m from the payroll site
        "n_robots": n_robots, "start": [(3.0, 11.6), (2.6, 11.8), (3.4, 11.8)][:n_robots]
        if n_robots > 1 else (3.0, 11.6), "start_yaw": 0.4})
    physics, task = env.physics, env.task
    world_map = physics.world_map()
    policy = uniform_random_policy(env.action_spec(), 3)
    time_step = env.reset()
    for step in range(40):
        obs = time_step.observation
        poses = physics.courier_poses()
        np.testing.assert_array_equal(obs["pose"], poses)
        quat = physics.data.qpos[physics._qpos_idx[:, 3:]]  # pylint: disable=protected-access
        yaw = np.arctan2(2 * (quat[:, 0] * quat[:, 3] + quat[:, 1] * quat[:, 2]),
                         1 - 2 * (quat[:, 2] ** 2 + quat[:, 3] ** 2))
        np.testing.assert_allclose(obs["pose"][:, 2], yaw, atol=1e-12)
        np.testing.assert_array_equal(obs["wheel_speed"], physics.wheel_speeds())
        np.testing.assert_array_equal(obs["target_offset"], physics.target_offsets())
        for k, (x, y, yaw_k) in enumerate(poses):
            np.testing.assert_allclose(obs["obstacle_offset"][k],
                                       _brute_obstacle_offsets(world_map, x, y, yaw_k),
                                       atol=1e-12)
        # pylint: disable-next=protected-access
        state = {"serviced": task._serviced, "errands_done": task._errands_done,
                 "carrying": task._carrying}
        for key, value in state.items():
            np.testing.assert_array_equal(obs[key], value, key)
        assert obs["time"][0] == pytest.approx(physics.time(), abs=1e-9)
        assert obs["time"][0] == round(step * env.control_timestep(), 9)
        action = policy(time_step)
        action[2::3] = 1.0 if step in (1, 20) else 0.0
        time_step = env.step(action)
        # The wheel-speed sensor is the joint speed after the step: in sync with the state.
        np.testing.assert_array_equal(
            time_step.observation["wheel_speed"].ravel(),
            physics.data.qvel[physics._wheel_dof_idx.ravel()])  # pylint: disable=protected-access
    # payroll, at step 1: the first courier to ask holds it (one at a time); the others
    # are served at step 20 only if the holder has left its service radius by then
    assert time_step.observation["serviced"][0, 1] == 1.0


def test_unknown_domain_and_task():
    with pytest.raises(ValueError, match="courier"):
        suite.load("kitchen", "errands")
    with pytest.raises(ValueError, match="errands"):
        suite.load("courier", "dance")


def test_office_is_a_deprecated_alias_of_the_courier_domain():
    with pytest.warns(DeprecationWarning, match="'courier'"):
        env = suite.load("office", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0})
    fresh = suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0})
    for name, value in env.reset().observation.items():
        np.testing.assert_array_equal(value, fresh.reset().observation[name])
    with pytest.warns(DeprecationWarning, match="world_map"):
        assert env.physics.office_map() == env.physics.world_map()


# -- dm-control's remaining suite checks, the random start, actions, time, cameras -------------
ERRAND_STATE = ("serviced", "errands_done", "carrying")


@pytest.mark.parametrize("domain,task", TASKS)
def test_initial_state_is_randomized(domain, task):
    for kwargs in ({}, {"start": "random"}):
        env = suite.load(domain, task, task_kwargs=dict(kwargs, random=42))
        obs1, obs2 = env.reset().observation, env.reset().observation
        assert obs1["pose"][0, 2] != obs2["pose"][0, 2]              # heading
        if kwargs:
            assert not np.allclose(obs1["pose"][0, :2], obs2["pose"][0, :2])


@pytest.mark.parametrize("domain,task", TASKS)
def test_random_starts_are_deterministic_per_seed_and_free(domain, task):
    kwargs = {"start": "random", "n_robots": 2}
    t1 = list(make_trajectory(domain, task, 7, kwargs, num_episodes=3, max_steps_per_episode=3))
    t2 = list(make_trajectory(domain, task, 7, kwargs, num_episodes=3, max_steps_per_episode=3))
    t3 = list(make_trajectory(domain, task, 8, kwargs, num_episodes=3, max_steps_per_episode=3))
    for s1, s2 in zip(t1, t2):
        assert s1.step_type == s2.step_type and s1.reward == s2.reward
        for key in s1.observation:
            np.testing.assert_array_equal(s1.observation[key], s2.observation[key], key)
    firsts = [s.observation["pose"] for s in t1 if s.first()]
    assert len(firsts) == 3 and not np.allclose(firsts[0], firsts[1])
    assert not np.allclose(firsts[0], [s.observation["pose"] for s in t3 if s.first()][0])
    env = suite.load(domain, task, task_kwargs={"start": "random", "random": 3})
    for _ in range(50):
        env.reset()
        assert env.physics.clearances()[0] >= 0.1 - 1e-9
        np.testing.assert_allclose(env.physics.courier_poses()[0, :2], env.task.start_point)


@pytest.mark.parametrize("domain,task", TASKS)
def test_observations_dont_contain_constant_elements(domain, task):
    """dm-control's check, except the errand state (see the `Errands` docstring)."""
    trajectory = make_trajectory(domain, task, 0, {"n_robots": 2}, num_episodes=2,
                                 max_steps_per_episode=100)
    observations = {}
    for time_step in trajectory:
        for name, array in time_step.observation.items():
            observations.setdefault(name, []).append(array)
    for name, arrays in observations.items():
        constant = np.all(np.array(arrays) == arrays[0], axis=0)
        if name in ERRAND_STATE:
            assert np.all(constant), name     # no random action asks for service at a target?
        elif name in ("courier_seen", "target_busy"):
            # constant here as the errand state is: in range all along, no target held
            assert np.all(constant), name
        else:
            assert not np.any(constant), name


def test_normalized_actions_conform_to_the_benchmarking_range():
    env = suite.load("courier", "errands", task_kwargs={"normalized_actions": True,
                                                       "n_robots": 2})
    spec = env.action_spec()
    np.testing.assert_array_equal(spec.minimum, -np.ones(6))
    np.testing.assert_array_equal(spec.maximum, np.ones(6))
    assert spec.name.split(",")[:3] == ["courier0_v", "courier0_omega", "courier0_service"]
    for time_step in step_environment(env, uniform_random_policy(spec, 0)):
        if not time_step.first():
            assert 0.0 <= time_step.reward <= 1.0


def test_normalized_actions_are_speed_and_turn_rate():
    """(v_n, omega_n) = (0.5, 0.25) and the wheel speeds it stands for drive the same way."""
    physical = suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0})
    normal = suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0,
                                                          "normalized_actions": True})
    physical.reset(), normal.reset()
    w_max = physical.physics.wheel_speed_limit
    for _ in range(10):
        a = physical.step([w_max * 0.25, w_max * 0.75, 0.0]).observation
        b = normal.step([0.5, 0.25, -1.0]).observation
    np.testing.assert_allclose(a["pose"], b["pose"], atol=1e-12)
    assert b["pose"][0, 2] > 0.3                      # turned left
    # Out-of-range values are clipped to the bounds.
    normal.reset(), physical.reset()
    np.testing.assert_allclose(normal.step([5.0, 0.0, 0.0]).observation["pose"],
                               physical.step([30.0, 30.0, 0.0]).observation["pose"], atol=1e-12)


@pytest.mark.parametrize("normalized", [False, True])
@pytest.mark.parametrize("n_robots", [1, 3])
def test_compiled_action_equals_the_python_one(normalized, n_robots):
    """`before_step`'s compiled action (`kernels.apply_action`) against `reference_action`:
    the wheel commands written to MuJoCo's actuators, as bit patterns, and whether service is
    asked, for random actions in and out of range and on the bounds."""
    env = suite.load("courier", "errands", task_kwargs={"normalized_actions": normalized,
                                                       "n_robots": n_robots})
    env.reset()
    task, physics = env.task, env.physics
    spec = env.action_spec()
    asked = []
    task._service = lambda physics_, request: asked.append(request.tolist())
    rng = np.random.default_rng(4)
    threshold = 0.0 if normalized else 0.5
    for i in range(400):
        action = rng.uniform(-2.0, 2.0, spec.shape) * spec.maximum
        if i % 4 == 0:
            action = np.where(rng.random(spec.shape) < 0.5, spec.minimum, spec.maximum)
        wheels, service = task.reference_action(action)
        asked.clear()
        task.before_step(action, physics)
        ctrl = physics.data.ctrl[physics._ctrl_index]
        assert ctrl.view(np.int64).tolist() == np.array(wheels).view(np.int64).tolist(), i
        want = [v > threshold for v in service]
        assert asked == ([want] if any(want) else []), i


@pytest.mark.parametrize("action", [np.zeros(2), np.zeros(6), np.zeros((1, 3)), [],
                                    [0.0, np.nan, 0.0], [np.inf, 0.0, 0.0], ["a", 0, 0], None])
def test_bad_actions_raise_one_line_naming_the_expected_shape(action):
    env = suite.load("courier", "errands")
    env.reset()
    with pytest.raises(ValueError) as info:
        env.step(action)
    message = str(info.value)
    assert "\n" not in message and "expected" in message and "(3,)" in message


def test_time_does_not_drift():
    env = suite.load("courier", "errands", task_kwargs={"control_timestep": 0.005,
                                                       "time_limit": 40.0})
    env.reset()
    for _ in range(6640):
        obs = env.step(np.zeros(3)).observation
    assert obs["time"][0] == 33.2
    assert env.physics.data.time != 33.2            # what MuJoCo's own clock says


def test_cameras_are_named_and_turn_with_their_courier():
    env = suite.load("courier", "errands", task_kwargs={"n_robots": 3})
    model = env.physics.model
    names = {model.id2name(i, "camera") for i in range(model.ncam)}
    assert names == {"top"} | {f"courier{k}_{c}" for k in range(3) for c in ("track", "ego")}
    doc = suite.courier.Errands.__doc__
    assert all(n.replace("0", "{k}").replace("1", "{k}").replace("2", "{k}") in doc
               for n in names)
    for yaw in (0.0, 2.0, -2.5):
        env.physics.place_courier(1, 6.0, 12.0, yaw)
        for cam in ("courier1_track", "courier1_ego"):
            look = -env.physics.named.data.cam_xmat[cam].reshape(3, 3)[:, 2]
            assert np.arctan2(look[1], look[0]) == pytest.approx(yaw, abs=1e-6), cam
            assert look[2] < 0                       # looking ahead and down


def test_free_camera_frames_the_office():
    """Rendered from the free camera, the office (not the black background) fills the frame."""
    env = suite.load("courier", "errands")
    env.reset()
    image = env.physics.render(240, 320, camera_id=-1)
    background = np.all(image < 10, axis=-1)
    assert background.mean() < 0.4        # was 0.9 before the <statistic>: a far, small office
    assert image[~background].mean() > 80


@pytest.mark.parametrize("n_robots", [1, 3])
def test_compiled_observation_equals_the_python_one_bit_for_bit(n_robots):
    """`Errands.observation_flat` (compiled, `suite/kernels.py`) against the readable
    `task.observation_values`, compared as bit patterns (a -0.0 for a 0.0 fails too), at random
    poses in and around the office (outside its cell grid every box is a candidate), right
    against walls, and for K above and below the candidate lists' size."""
    import mujoco
    env = suite.load("courier", "errands", task_kwargs={"n_robots": n_robots, "start": "I00"})
    physics = env.physics
    rng = np.random.default_rng(11)
    extra = rng.normal(size=(n_robots, 13))
    lo, hi = physics.boxes.lo, physics.boxes.hi
    for i in range(600):
        for k in range(n_robots):
            x, y = rng.uniform(-4.0, 22.0, 2)
            if i % 3 == 0:                         # on a box face or corner
                b = int(rng.integers(len(lo)))
                x = float(rng.choice([lo[b, 0], hi[b, 0], rng.uniform(lo[b, 0], hi[b, 0])]))
                y = float(rng.choice([lo[b, 1], hi[b, 1]]))
            physics.place_courier(k, x, y, rng.uniform(-np.pi, np.pi))
        mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
        for k_nearest in (6, 2):
            reference = np.array(task.observation_values(physics, k_nearest,
                                                         extra=extra.tolist()))
            compiled = env.task.observation_flat(physics, k_nearest, extra)
            assert compiled.shape == reference.shape
            assert np.array_equal(compiled.view(np.int64), reference.view(np.int64)), i
            into = np.full(reference.shape, np.nan)        # into a given array (reuse)
            assert env.task.observation_flat(physics, k_nearest, extra, out=into) is into
            assert np.array_equal(into.view(np.int64), reference.view(np.int64)), i


def test_huge_finite_actions_are_clipped_and_infinite_ones_refused():
    """A finite action whose sum overflows is a valid action (clipped to the spec), while
    an infinite or NaN value is refused with the one-line error."""
    env = suite.load("courier", "errands", task_kwargs={"start": "I12"})
    env.reset()
    env.step(np.array([1e308, 1e308, 0.0]))
    spec = env.action_spec()
    np.testing.assert_array_equal(env.physics.data.ctrl[:2], spec.maximum[:2])
    for bad in ([np.inf, 0.0, 0.0], [0.0, -np.inf, 0.0], [0.0, 0.0, np.nan]):
        with pytest.raises(ValueError, match="finite"):
            env.step(np.array(bad))


def test_what_couriers_sense_of_each_other_is_the_geometry():
    env = suite.load("courier", "errands", task_kwargs={
        "n_robots": 3, "start": [(12.0, 12.0), (13.0, 12.2), (12.0, 15.5)],
        "start_yaw": [0.0, 3.0, -1.5]})
    obs = env.reset().observation
    poses = env.physics.courier_poses()
    for k in range(3):
        others = [j for j in range(3) if j != k]
        x, y, yaw = poses[k]
        c, s = np.cos(yaw), np.sin(yaw)
        for i, j in enumerate(others):
            d = poses[j, :2] - poses[k, :2]
            local = [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
            seen = float(np.hypot(*d) <= 4.0)
            assert obs["courier_seen"][k, i] == seen
            np.testing.assert_allclose(obs["courier_offset"][k, i],
                                       np.multiply(local, seen), atol=1e-12)
            rel = (poses[j, 2] - yaw + np.pi) % (2 * np.pi) - np.pi
            np.testing.assert_allclose(obs["courier_heading"][k, i], rel * seen, atol=1e-12)
    # 0 -> 1: 1.0 m ahead, 0.2 m left: the footprints (0.21 m each) touch after
    # 1.0 - sqrt(0.42^2 - 0.2^2) m; the way back is free.
    r = env.physics.footprint_radius
    np.testing.assert_allclose(obs["free_distance"][0], [1.0 - np.sqrt((2 * r) ** 2 - 0.04),
                                                         1.0], atol=1e-9)
    assert obs["courier_seen"][0, 1] == 1.0 and obs["courier_seen"][2, 0] == 1.0
    ts = env.step(np.tile([10.0, 10.0, 0.0], 3))
    for _ in range(5):
        ts = env.step(np.tile([10.0, 10.0, 0.0], 3))
    v = env.physics.courier_velocities()
    x, y, yaw = env.physics.courier_poses()[0]
    c, s = np.cos(yaw), np.sin(yaw)
    np.testing.assert_allclose(ts.observation["courier_velocity"][0, 0],
                               [c * v[1][0] + s * v[1][1], -s * v[1][0] + c * v[1][1]],
                               atol=1e-12)
