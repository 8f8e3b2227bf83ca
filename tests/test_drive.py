"""Differential-drive kinematics: commanded (v, omega) is what the courier does in steady state."""
import math

import mujoco as mj
import numpy as np
import pytest

from hdca_mj.suite import courier


# Including the agent's top command: 1.0 m/s turning at 4.0 rad/s (4 m/s^2 sideways).
@pytest.mark.parametrize("v,omega", [(1.0, 0.0), (1.0, 1.5), (0.5, -1.0), (1.0, 4.0),
                                     (1.0, -4.0)])
def test_steady_state_speed_and_yaw_rate(v, omega):
    physics = courier.Physics.from_xml_string(*courier.get_model_and_assets(1))
    omap = physics.world_map()
    radius, track = omap["wheel_radius"], omap["axle_track"]
    m, d = physics.model.ptr, physics.data.ptr
    # Outside the office walls (the floor plane is infinite for collisions): nothing to hit.
    physics.place_courier(0, -30.0, -30.0, 0.3)
    physics.set_wheel_speeds(0, (v - omega * track / 2) / radius, (v + omega * track / 2) / radius)
    dt = m.opt.timestep
    mj.mj_step(m, d, int(1.0 / dt))              # 1 s to reach steady state
    speeds, yaw_rates, yaws = [], [], []
    for _ in range(int(1.0 / dt)):              # then measure for 1 s
        mj.mj_step(m, d)
        x, y, yaw = physics.courier_poses()[0]
        vel = d.qvel[:2]
        speeds.append(vel[0] * math.cos(yaw) + vel[1] * math.sin(yaw))
        yaws.append(yaw)
    yaw_rates = np.diff(np.unwrap(yaws)) / dt
    assert np.mean(speeds) == pytest.approx(v, rel=0.05)
    if omega == 0.0:
        assert abs(np.mean(yaw_rates)) < 0.05 * v / track
    else:
        assert np.mean(yaw_rates) == pytest.approx(omega, rel=0.05)
    assert physics.wall_contacts()[0] == 0
    assert d.warning.number.sum() == 0


def test_straight_run_down_a_hallway():
    """In the office: 1 m/s east along hallway y = 12 (no obstacles) for 2 s."""
    physics = courier.Physics.from_xml_string(*courier.get_model_and_assets(1))
    m, d = physics.model.ptr, physics.data.ptr
    physics.place_courier(0, 1.0, 12.0, 0.0)
    w = 1.0 / physics.world_map()["wheel_radius"]
    physics.set_wheel_speeds(0, w, w)
    mj.mj_step(m, d, 400)
    x, y, yaw = physics.courier_poses()[0]
    assert 2.7 < x < 3.05 and abs(y - 12.0) < 0.03 and abs(yaw) < 0.02
    # In the middle of the 2 m hallway: block faces 1.0 m either side, footprint radius 0.21
    # (the wheel spheres, 0.15 m off the centre line, 0.06 m in radius).
    assert physics.clearances()[0] == pytest.approx(1.0 - physics.footprint_radius, abs=0.03)


# The agent's top command: forward 1.0 m/s while turning at 4.0 rad/s.
AGENT_TOP_SPEED, AGENT_TOP_TURN_RATE = 1.0, 4.0


def test_wheel_ctrlrange_admits_the_agents_top_command():
    physics = courier.Physics.from_xml_string(*courier.get_model_and_assets(3))
    omap = physics.world_map()
    radius, track = omap["wheel_radius"], omap["axle_track"]
    assert (radius, track) == (pytest.approx(0.06), pytest.approx(0.30))
    v, omega = AGENT_TOP_SPEED, AGENT_TOP_TURN_RATE
    fast = (v + omega * track / 2) / radius                 # (1.0 + 4 * 0.15) / 0.06
    slow = (v - omega * track / 2) / radius
    assert fast == pytest.approx(26.67, abs=0.01) and slow == pytest.approx(6.67, abs=0.01)
    model = physics.model
    assert model.nu == 6
    for i in range(model.nu):
        assert model.actuator_ctrllimited[i], model.id2name(i, "actuator")
        lo, hi = model.actuator_ctrlrange[i]
        for command in (fast, slow, -fast, -slow):          # either turn, either direction
            assert lo <= command <= hi, (model.id2name(i, "actuator"), command, (lo, hi))
    assert omap["wheel_speed_limit"] >= fast
    # And the action spec lets the agent send it.
    from hdca_mj import suite
    spec = suite.load("courier", "errands", task_kwargs={"n_robots": 3}).action_spec()
    wheels = np.arange(spec.shape[0]) % 3 != 2
    assert np.all(spec.maximum[wheels] >= fast) and np.all(spec.minimum[wheels] <= -fast)
