"""Navigation that always recovers: the speed bound alone, the free-distance sensor against a
slow reference, couriers that used to pin themselves, pinned runs failing, a small stress run."""
import math

import numpy as np
import pytest

from hdca_mj import rollout
from hdca_mj.studies import stress
from hdca_mj.agent import load_domain
from hdca_mj.agent.navigation import SpeedParams, forward_speed, target_weight
from kinematic_office import KinematicOffice

P = SpeedParams(speed=1.0, stop_distance=0.05, braking_time=0.2, reverse_speed=0.3)
DOMAIN = load_domain()
DT = DOMAIN.param("cognition", "dt")


# ------------------------------------------------------------------ the speed bound alone
def test_free_space_keeps_the_papers_constant_speed():
    assert forward_speed(1.0, 1.0, P) == 1.0
    assert forward_speed(0.25, 0.0, P) == 1.0       # s_stop + v tau is free ahead
    assert target_weight(1.0, P) == 1.0


def test_brakes_stops_and_backs_off_as_the_way_ahead_closes():
    assert forward_speed(0.15, 1.0, P) == pytest.approx(0.5)
    assert forward_speed(0.05, 1.0, P) == pytest.approx(0.0)
    assert forward_speed(0.0, 1.0, P) == pytest.approx(-0.25)   # touching: backs off
    assert forward_speed(0.0, 1.0, SpeedParams(1.0, 0.5, 0.2, 0.3)) == -0.3  # at most v_rev
    # Backing off only as far as the room behind allows; boxed in: the midpoint.
    assert forward_speed(0.0, 0.05, P) == pytest.approx(-0.125)
    assert forward_speed(0.0, 0.1, P) == pytest.approx(-0.25)
    # The attractor fades with the speed; backing off it is 0.
    assert target_weight(0.5, P) == 0.5 and target_weight(-0.2, P) == 0.0


# --------------------------------------------------------- the sensor against a reference
def test_free_distance_matches_a_marched_reference():
    env = rollout.make_env("I00", 1, 10.0, 0.0, DT)
    physics = env.physics
    office = KinematicOffice(physics.world_map(), (0.0, 18.0))
    rng = np.random.default_rng(3)
    checked = near = 0
    while checked < 150:
        x, y = stress.free_point(rng, physics)
        yaw = float(rng.uniform(-math.pi, math.pi))
        ahead, behind = physics.boxes.free_distances(x, y, math.cos(yaw), math.sin(yaw))
        ref = office.free_distance(np.array([x, y]), yaw)
        # The reference marches in 5 mm steps: it overshoots by less than one step.
        assert ref[0] - 0.006 <= ahead <= ref[0] + 1e-9, (x, y, yaw)
        assert ref[1] - 0.006 <= behind <= ref[1] + 1e-9, (x, y, yaw)
        near += ahead < 1.0
        checked += 1
    assert near > 20          # the sample hits boxes often enough to mean something


def test_both_rays_in_one_pass_equal_two_single_rays():
    """The sensor's one-pass form against `_ray_to_rounded_boxes` forward and back, to the
    last bit, at random points (free, touching, inside boxes) and axis-parallel headings."""
    from hdca_mj.suite import sensing
    env = rollout.make_env("I00", 1, 10.0, 0.0, DT)
    physics = env.physics
    boxes = physics.boxes.tuples
    r = physics.footprint_radius
    rng = np.random.default_rng(11)
    for i in range(3000):
        x, y = rng.uniform(-1.5, 19.5, 2)
        yaw = (float(rng.uniform(-math.pi, math.pi)) if i % 4
               else float(rng.integers(-2, 3)) * math.pi / 2)
        c, s = math.cos(yaw), math.sin(yaw)
        both = sensing.rays_both_ways(x, y, c, s, boxes, r, 1.0)
        single = (sensing.ray_to_rounded_boxes(x, y, c, s, boxes, r, 1.0),
                  sensing.ray_to_rounded_boxes(x, y, -c, -s, boxes, r, 1.0))
        assert both == single, (x, y, yaw)


# ------------------------------------------------ starts and headings that used to pin
@pytest.mark.parametrize("start,yaw_deg", [((-0.34, 13.53), None),   # --seed 5, 110 degrees
                                           ((8.09, -0.43), -78.0),
                                           ((6.35, 3.74), -76.0),
                                           ((17.61, 5.17), 150.0)])
def test_couriers_that_pinned_themselves_now_complete_without_contact(start, yaw_deg):
    from hdca_mj.harness.experiments import start_yaw
    yaw = start_yaw(5) if yaw_deg is None else math.radians(yaw_deg)
    env = rollout.make_env(start, 1, 150.0, yaw, DT)
    result, _ = rollout.run_errands(DOMAIN, "AR", start, env=env)
    r = result.record
    assert r["status"] == "completed", (r["status"], r["reason"])
    assert r["wall_contact_steps"] == 0 and r["contact_intervals_s"] == []
    assert r["min_clearance_m"] > 0.0


class _Ram:
    """Drives straight ahead at full wheel speed, whatever is in the way."""
    finished = False

    def step(self, observation):
        return np.array([20.0, 20.0, 0.0])


def test_a_pinned_courier_ends_its_run_failed_with_the_reason():
    env = rollout.make_env((0.0, 13.5), 1, 60.0, math.pi, DT)   # facing the west wall
    outcome = rollout.rollout(env, [_Ram()])
    assert outcome["pinned"][0] and not outcome["timeout"]
    assert outcome["wall_contacts"][0] == rollout.PINNED_CONTACT_TICKS
    (t0, t1), = outcome["contact_intervals"][0]
    assert t1 - t0 == pytest.approx((rollout.PINNED_CONTACT_TICKS - 1) * DT)
    assert t1 < 3.0                    # ended there, not at the time limit
    status, reason = rollout.run_status(False, False, int(outcome["wall_contacts"][0]), True)
    assert status == "failed" and reason.startswith("pinned")
    assert rollout.run_status(True, True, 1, False)[0] == "failed"
    assert rollout.run_status(True, True, 0, False) == ("completed", None)
    assert rollout.run_status(False, False, 0, False)[0] == "timeout"


# ------------------------------------------------------------------------ a small stress
@pytest.mark.slow
def test_a_small_stress_run_never_pins_times_out_or_touches():
    cases = stress.make_cases(24, 2, 11, DOMAIN, ("AR",))
    assert len({c.start for c in cases}) == len(cases)
    assert any(c.switch_time > 0 for c in cases[:24])
    results = stress.run_stress(cases)
    summary = stress.summarise(results)
    nav = summary["navigation"]
    assert nav["statuses"] == {"arrived": 24}, nav
    assert summary["AR"]["statuses"] == {"completed": 2}
    for s in summary.values():
        assert s["pinned"] == 0 and s["timeouts"] == 0 and s["contact_steps"] == 0
    # The same cases give the same results (serial here; the CLI's workers only compute).
    assert stress.run_case(DOMAIN, cases[0]) == results[0]


# ------------------------- near-equal priorities: the overtaken-by-the-wall task switch
NEAR_EQUAL = {"MailLetter": 5.2, "RetrieveCheck": 4.9, "GetPensFromAO": 5.1,
              "GetPensFromSC": 5.0, "GetChild": 4.8}


@pytest.mark.slow
def test_hbi_trained_al_with_near_equal_priorities_recovers_after_its_task_switch(tmp_path):
    """AL completes GetPensFromAO, turns to GetPensFromSC and is overtaken by RetrieveCheck
    next to the west wall: the U-turn there used to pin it against the wall."""
    from hdca_mj.harness import experiments
    from hdca_mj.util.resources import data_dir
    text = (data_dir("experiments") / "hbi.toml").read_text()
    text = text.replace('extra_starts = "midpoints"', "extra_starts = []")
    text += "\n[domain.initial.intentions]\n" + "".join(
        f'{k} = {{ value = {v}, unit = "activation", why = "near-equal" }}\n'
        for k, v in NEAR_EQUAL.items())
    path = tmp_path / "near_equal.toml"
    path.write_text(text)
    exp = experiments.load_experiment(path)
    learned = experiments.train(exp)
    assert learned["training"]["runs"][-1]["criterion_met"]
    braked = 0
    for start in ("I00", "I20", "I23", "I31"):
        env = rollout.make_env(start, 1, 150.0, 0.0, DT)
        result, _ = rollout.run_errands(exp.domain, "AL", start, learned=learned, env=env)
        r = result.record
        switches = [t for t in r["transitions"]
                    if t["cause"] == "overtaken" and t["from"] == "GetPensFromSC"]
        assert switches, (start, r["transitions"])
        assert r["status"] == "completed" and r["wall_contact_steps"] == 0, (start, r["reason"])
        braked += r["braking_ticks"] > 0
    assert braked >= 1      # the speed bound acted where the constant speed pinned couriers


def test_free_distance_of_a_rotated_box_in_its_own_frame():
    """The rotated-box path gives the axis-aligned path's values for boxes turned by 90
    degrees (the same boxes), at random poses."""
    env = rollout.make_env("I00", 1, 10.0, 0.0, DT)
    physics = env.physics
    rng = np.random.default_rng(5)
    points = [stress.free_point(rng, physics) for _ in range(60)]
    yaws = rng.uniform(-math.pi, math.pi, size=60)
    aligned = [physics.boxes.free_distances(x, y, math.cos(a), math.sin(a))
               for (x, y), a in zip(points, yaws)]
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    boxes = physics.boxes
    boxes.rot = np.tile(turn, (len(boxes.half), 1, 1))
    boxes.half = boxes.half[:, ::-1].copy()
    boxes.tuples = None
    rotated = [physics.boxes.free_distances(x, y, math.cos(a), math.sin(a))
               for (x, y), a in zip(points, yaws)]
    np.testing.assert_allclose(rotated, aligned, atol=1e-9)
    assert sum(a < 1.0 for a, _ in aligned) > 5


@pytest.mark.slow
def test_stress_on_two_workers_equals_serial():
    cases = stress.make_cases(4, 0, 2, DOMAIN)
    assert stress.run_stress(cases, workers=2) == stress.run_stress(cases)


class _Wander:
    """Random wheel speeds (seeded), held for a few ticks: grazes, hits and leaves walls."""
    finished = False

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)
        self.ticks, self.wheels = 0, (0.0, 0.0)

    def step(self, observation):
        if self.ticks % 5 == 0:
            self.wheels = tuple(self.rng.uniform(-25.0, 25.0, 2))
        self.ticks += 1
        return np.array([*self.wheels, 0.0])


@pytest.mark.parametrize("seed", [0, 1])
def test_contacts_looked_up_only_near_the_office_are_every_contact(seed, monkeypatch):
    """Contacts are looked up only when a footprint is within CONTACT_CHECK_MARGIN of the
    office; looking them up at every tick finds the same ones (a wandering courier in a
    corridor corner touches walls many times)."""
    def outcome():
        env = rollout.make_env((0.0, 13.5), 1, 30.0, 0.3, DT)
        return rollout.rollout(env, [_Wander(seed)])
    gated = outcome()
    monkeypatch.setattr(rollout, "CONTACT_CHECK_MARGIN", math.inf)
    every = outcome()
    assert every["wall_contacts"][0] > 0
    assert gated["wall_contacts"].tolist() == every["wall_contacts"].tolist()
    assert gated["contact_intervals"] == every["contact_intervals"]
