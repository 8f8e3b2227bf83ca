"""Worlds and domains as data: a world built from files in a test, a sixth target, a 3x3
office, eq. 1's links, and no office name in the code outside the world loader."""
from __future__ import annotations

import ast
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hdca_mj import rollout, suite
from hdca_mj.agent.cognition import CognitiveState, CognitiveSystem, reference_step
from hdca_mj.agent.domain import DomainError, load_domain
from hdca_mj.util.resources import data_dir
from hdca_mj.suite.world import WorldError, load_world

ASSETS = data_dir("assets")
DOMAIN = data_dir("tasks") / "office_errands.toml"


def _sixth_target_world(tmp: Path) -> Path:
    """The office with a printer (a sixth target on block_11's west face) serving a new
    errand: only data files change."""
    xml = (ASSETS / "office.xml").read_text().replace(
        '<site name="target_child_pickup"',
        '<site name="target_printer" class="target" pos="7.0 9.0 0.25" size="0.2 0.25 0.25"/>\n'
        '    <site name="target_child_pickup"')
    (tmp / "printer.xml").write_text(xml)
    manifest = (ASSETS / "office.world.toml").read_text().replace(
        'mjcf = "office.xml"', 'mjcf = "printer.xml"') + (
        '\n[targets.printer]\napproach = [6.0, 9.0]\nerrand = "get_printout"\n'
        'label = "printer"\n')
    manifest = manifest.replace("child = 0\n", "child = 0\nprintout = 0\n")
    manifest += '\n[errands.get_printout]\nitem = "printout"\nset = 1\n'
    path = tmp / "printer.world.toml"
    path.write_text(manifest)
    return path


def _sixth_task_domain(tmp: Path) -> Path:
    text = DOMAIN.read_text()
    text = text.replace("[desires]", '[tasks.GetPrintout]\ntarget = "printer"\n'
                        'desire = "getPrintout"\n\n[desires]')
    text = text.replace('"getChild"]', '"getChild", "getPrintout"]')
    text = text.replace("[initial.desires]", 'GetPrintout = { value = 2.0, unit = "activation", '
                        'why = "test" }\n\n[initial.desires]')
    text = text.replace("\n# ---------------------------------------------------------------"
                        "------------------------\n# Coefficients.",
                        '\ngetPrintout = { value = 6.0, unit = "activation", why = "test" }\n'
                        "\n# Coefficients.", 1)
    path = tmp / "printer_errands.toml"
    path.write_text(text)
    return path


def test_a_sixth_target_is_data_only(tmp_path):
    world = _sixth_target_world(tmp_path)
    domain = load_domain(_sixth_task_domain(tmp_path))
    assert "GetPrintout" in domain.tasks
    w = load_world(world)
    assert w.targets[-1] == "printer" and w.errands[-1] == "get_printout"
    result, _ = rollout.run_errands(domain, "AR", "I12", world=world)
    rec = result.record
    assert rec["status"] == "completed", rec
    assert "GetPrintout" in rec["sequence"]
    assert rec["errands_done"] if "errands_done" in rec else True


def _grid_world(tmp: Path, n: int = 3, drop: tuple = ()) -> Path:
    """An office of n x n intersections 6 m apart (blocks 4 m), with the office's five
    target names on block faces and the west wall, written as files."""
    top = 6.0 * (n - 1)
    blocks = "\n".join(
        f'    <geom name="block_{r}{c}" class="block" pos="{6 * c + 3} {top - 6 * r - 3} 0.5"/>'
        for r in range(n - 1) for c in range(n - 1))
    h = top / 2 + 1.2
    walls = (f'    <geom name="wall_north" class="wall" pos="{top / 2} {top + 1.1} 0.5" size="{h} 0.1 0.5"/>\n'
             f'    <geom name="wall_south" class="wall" pos="{top / 2} -1.1 0.5" size="{h} 0.1 0.5"/>\n'
             f'    <geom name="wall_east" class="wall" pos="{top + 1.1} {top / 2} 0.5" size="0.1 {h} 0.5"/>\n'
             f'    <geom name="wall_west" class="wall" pos="-1.1 {top / 2} 0.5" size="0.1 {h} 0.5"/>')
    sites = {"mail_room": ((top - 1, 3.0), (top, 3.0)), "payroll": ((3.0, top - 1), (3.0, top)),
             "supply_cabinet": ((-1.0, 2.0), (0.0, 2.0)), "admin_office": ((1.0, top - 3), (0.0, top - 3)),
             "child_pickup": ((top - 3, top - 1), (top - 3, top))}
    site_xml = "\n".join(f'    <site name="target_{t}" class="target" pos="{s[0]} {s[1]} 0.25" '
                         'size="0.2 0.2 0.25"/>' for t, (s, _) in sites.items())
    src = (ASSETS / "office.xml").read_text()
    head = src[:src.index("    <!-- office blocks")]
    xml = (head + blocks + "\n" + walls + "\n" + site_xml + "\n  </worldbody>\n</mujoco>\n")
    xml = xml.replace('<mujoco model="office">', '<mujoco model="grid">')
    (tmp / "grid.xml").write_text(xml)
    names = [f"I{r}{c}" for r in range(n) for c in range(n)]
    segs = [(f"I{r}{c}", f"I{r}{c + 1}") for r in range(n) for c in range(n - 1)]
    segs += [(f"I{r}{c}", f"I{r + 1}{c}") for r in range(n - 1) for c in range(n)]
    segs = [s for s in segs if s not in drop]
    office = tomllib.loads((ASSETS / "office.world.toml").read_text())
    lines = ['[world]', 'name = "grid"', 'mjcf = "grid.xml"',
             f"interior = [[-1.0, -1.0], [{top + 1}, {top + 1}]]", "hallway_width = 2.0",
             'default_start = "I00"', "", "[intersections]"]
    lines += [f"{nm} = [{6.0 * int(nm[2])}, {top - 6.0 * int(nm[1])}]" for nm in names]
    lines += ["", "[hallways]", "segments = [" + ", ".join(f'["{a}", "{b}"]' for a, b in segs)
              + "]", ""]
    for t, (_, a) in sites.items():
        lines += [f"[targets.{t}]", f"approach = [{a[0]}, {a[1]}]",
                  f'errand = "{office["targets"][t]["errand"]}"', ""]
    lines += ["[carrying]"] + [f"{k} = {v}" for k, v in office["carrying"].items()] + [""]
    for e, spec in office["errands"].items():
        lines += [f"[errands.{e}]"] + [f'{k} = {v!r}'.replace("'", '"') for k, v in spec.items()] + [""]
    path = tmp / "grid.world.toml"
    path.write_text("\n".join(lines))
    return path


@pytest.fixture(scope="module")
def worlds(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("worlds")
    out = {"office": None, "grid3": str(_grid_world(tmp, 3))}
    if (ASSETS / "clinic.world.toml").is_file():
        out["clinic"] = "clinic"
    return out


@pytest.mark.parametrize("name", ["office", "grid3", "clinic"])
def test_world_invariants_and_an_ar_run(worlds, name):
    if name not in worlds:
        pytest.skip(f"no {name} world shipped")
    world = worlds[name]
    w = load_world(world)
    env = suite.load("courier", "errands", task_kwargs={"world": world, "n_robots": 2,
                                                       "start_yaw": 0.0})
    omap = env.physics.world_map()
    assert list(omap["targets"]) == list(w.targets)
    ts = env.reset()
    spec = env.observation_spec()
    for k, v in ts.observation.items():
        assert v.shape == spec[k].shape, k
    assert ts.observation["target_offset"].shape == (2, len(w.targets), 2)
    assert ts.observation["carrying"][0].tolist() == list(w.initial_carrying)
    rng = np.random.default_rng(0)
    a = env.action_spec()
    for _ in range(30):                    # random actions: no MuJoCo warning, finite data
        ts = env.step(rng.uniform(a.minimum, a.maximum))
        assert all(np.all(np.isfinite(v)) for v in ts.observation.values())
    assert not env.physics.data.warning.number.any()
    # Every intersection and hallway midpoint is free hallway space.
    for p in list(w.intersections.values()) + list(w.midpoints()):
        assert env.physics.clearance_at([p])[0] > 0.2, p
    domain = load_domain(data_dir("tasks") / "clinic_rounds.toml") if name == "clinic" \
        else load_domain()
    result, _ = rollout.run_errands(domain, "AR", w.default_start, world=world,
                                    time_limit=250.0)
    assert result.record["status"] == "completed", result.record
    assert result.record["wall_contact_steps"] == 0


def test_a_missing_hallway_is_routed_around(tmp_path):
    world = _grid_world(tmp_path, 3, drop=(("I10", "I11"),))
    env = rollout.make_env("I10", world=str(world))
    from hdca_mj.agent.agent import make_navigator
    graph = make_navigator(load_domain(), env.physics.world_map()).graph
    length, waypoints = graph.route(np.array([0.0, 6.0]), np.array([6.0, 6.0]))
    assert length == pytest.approx(18.0)   # round the missing segment: via I00 or I20
    result, _ = rollout.run_errands(load_domain(), "AR", "I10", world=str(world))
    assert result.record["status"] == "completed"


def test_bad_worlds_are_one_line_errors(tmp_path):
    good = _grid_world(tmp_path, 3)
    text = good.read_text()
    cases = [
        (text.replace('errand = "mail_letter"', 'errand = "mail"'), "targets.mail_room.errand"),
        (text.replace('default_start = "I00"', 'default_start = "I99"'), "world.default_start"),
        (text.replace('["I00", "I01"]', '["I00", "X"]'), "hallways.segments"),
        (text.replace("hallway_width = 2.0", "hallway_width = -2.0"), "world.hallway_width"),
    ]
    for bad, field in cases:
        p = tmp_path / "bad.world.toml"
        p.write_text(bad)
        with pytest.raises(WorldError) as e:
            load_world(p)
        message = str(e.value)
        assert field in message and "\n" not in message and str(p) in message
    with pytest.raises(WorldError, match="valid choices are"):
        load_world("nowhere")


# ------------------------------------------------------------------------- eq. 1's links
def _link(value):
    return {"value": value, "unit": "1/s", "why": "test"}


def test_every_eq1_link_is_expressible_and_matches_the_reference():
    d = load_domain(overrides={"links": {
        "D.getPens": {"I.GetPensFromSC": _link(0.02), "B.MailLetter": _link(0.01)},
        "D.retrieveCheck": {"I.GetChild": _link(-0.01), "Bbar.GetChild": _link(0.01)},
        "I.RetrieveCheck": {"D.getChild": _link(0.01), "B.GetChild": _link(0.003),
                            "Bbar.MailLetter": _link(-0.002), "G.child_pickup": _link(0.02),
                            "I.GetChild": _link(-0.03)},
    }, "mechanisms": {"intention_desire": True}})
    k = d.coefficients
    rc, gc, ml = (d.tasks.index(t) for t in ("RetrieveCheck", "GetChild", "MailLetter"))
    assert k.intention_desire[d.desires.index("getPens"), d.tasks.index("GetPensFromSC")] == 0.02
    assert k.belief_desire[d.desires.index("getPens"), ml] == 0.01
    assert k.ground_cross[rc, gc] == 0.02 and k.sigma[rc, gc] == -0.03
    assert k.trigger[rc, d.desires.index("getChild")] == 1.0
    state = CognitiveState.initial(d)
    state.ground[:] = [0, 5, 0, 0, 5]
    state.set_done(ml)
    fast = state.copy()
    system = CognitiveSystem(k, 0.1, 1e-6)
    for _ in range(50):
        ref = reference_step(state, k, 0.1, 1e-6, mode=rc)
        system.step(fast, mode=rc)
        np.testing.assert_allclose(fast.vector(), ref.vector(), rtol=0, atol=1e-12)
        state = ref


@pytest.mark.parametrize("links, words", [
    ({"B.MailLetter": {"I.GetChild": _link(0.1)}}, "nothing feeds this derivative"),
    ({"G.payroll": {"I.GetChild": _link(0.1)}}, "nothing feeds this derivative"),
    ({"D.getPens": {"D.getChild": _link(0.1)}}, "cannot be linked here"),
    ({"D.getPens": {"G.payroll": _link(0.1)}}, "cannot be linked here"),
    ({"I.MailLetter": {"I.MailLetter": _link(-0.1)}}, "self term"),
    ({"I.MailLetter": {"I.GetChild": _link(0.1)}}, "must be < 0"),
    ({"I.MailLetter": {"B.MailLetter": _link(0.1)}}, "must be < 0"),
    ({"I.MailLetter": {"D.mailLetter": _link(-0.1)}}, "must be >= 0"),
    ({"I.Nothing": {"I.GetChild": _link(-0.1)}}, "unknown I element"),
])
def test_inexpressible_links_are_errors(links, words):
    with pytest.raises(DomainError) as e:
        load_domain(overrides={"links": links})
    assert words in str(e.value) and "\n" not in str(e.value)


def test_a_class_entry_outside_its_structure_is_an_error_not_dropped(tmp_path):
    text = DOMAIN.read_text().replace(
        '[coefficients.desire_trigger]',
        'rows = { MailLetter = { getPens = 0.01 } }\n\n[coefficients.desire_trigger]', 1)
    p = tmp_path / "d.toml"
    p.write_text(text)
    with pytest.raises(DomainError, match=r'links\."I.MailLetter"\] "D.getPens"'):
        load_domain(p)


def test_redundancy_sets_of_three_and_several(tmp_path):
    old = 'sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]'
    assert DOMAIN.read_text().count(old) == 1
    text = DOMAIN.read_text().replace(
        old, 'sets = [["GetPensFromSC", "GetPensFromAO", "GetChild"], ["MailLetter", "RetrieveCheck"]]')
    p = tmp_path / "d.toml"
    p.write_text(text)
    d = load_domain(p)
    assert len(d.redundancy_sets) == 2 and len(d.redundancy_sets[0]) == 3
    r = d.coefficients.redundancy
    sc, ao, gc = (d.tasks.index(t) for t in ("GetPensFromSC", "GetPensFromAO", "GetChild"))
    assert r[sc, ao] == r[ao, gc] == r[gc, sc] == 1.0
    from hdca_mj.agent.learning import bi_criterion_met, per_set_counts
    assert per_set_counts(["GetChild", "MailLetter"], d) == [1, 1]
    assert bi_criterion_met([1, 1]) and not bi_criterion_met([2, 1])
    bad = p.read_text().replace('"GetChild"], ["MailLetter"', '"GetChild"], ["GetChild"')
    p.write_text(bad)
    with pytest.raises(DomainError, match="two redundancy sets"):
        load_domain(p)


# ------------------------------------------------------------------------- no office names
def _office_names() -> set[str]:
    w = load_world()
    return set(w.targets) | set(w.errands) | set(w.intersections)


def _code_strings(path: Path):
    """Every string constant of a module but its docstrings, and every identifier."""
    tree = ast.parse(path.read_text())
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(id(body[0].value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            yield node.lineno, node.value
        elif isinstance(node, ast.Name):
            yield node.lineno, node.id


def test_no_module_but_the_world_loader_knows_an_office_name():
    """Targets, errands and intersections of the office appear in no package module's code
    (docstrings may show usage examples) except hdca_mj/suite/world.py; a target or errand
    name appears in no docstring or comment either."""
    package = Path(__file__).resolve().parents[1] / "hdca_mj"
    names = _office_names()
    word = re.compile(r"\b(" + "|".join(sorted(map(re.escape, names))) + r")\b")
    prose = re.compile(r"\b(" + "|".join(sorted(map(re.escape, names - set(
        load_world().intersections)))) + r")\b")
    found = []
    for path in sorted(package.rglob("*.py")):
        if path.name == "world.py" and path.parent.name == "suite":
            continue
        for line, text in _code_strings(path):
            for m in word.finditer(text):
                found.append(f"{path.relative_to(package)}:{line}: {m.group(0)}")
        for i, line in enumerate(path.read_text().splitlines(), 1):
            for m in prose.finditer(line):
                found.append(f"{path.relative_to(package)}:{i}: {m.group(0)} (text)")
    assert not found, "\n".join(found)


def test_the_clinic_experiment_names_its_world_and_domain():
    from hdca_mj.harness import experiments
    exp = experiments.load_experiment("clinic_bi")
    assert exp.world.endswith("clinic.world.toml") and exp.domain_path.endswith("clinic_rounds.toml")
    assert len(exp.test_starts) == 15 and len(exp.domain.redundancy_sets) == 2
    assert ("I11", "I12") not in {tuple(h) for h in rollout.world_physics(exp.world)
                                  .world_map()["hallways"]}
    # --world/--domain replace the file's: the office domain has no clinic targets.
    with pytest.raises(DomainError, match="not a target of the world"):
        experiments.load_experiment("clinic_bi", domain_path=str(DOMAIN))


@pytest.mark.parametrize("name", ["office", "grid3", "clinic"])
def test_the_suite_invariants_hold_in_every_world(worlds, name):
    """tests/test_suite.py's dm-control invariants (after dm_control's suite_test.py), in
    each world: every element named, two cameras at least, observations and rewards to the
    spec under random actions for 1 and 3 couriers without a MuJoCo warning, the same
    trajectory twice from the same seed, fresh observation arrays."""
    from test_suite import OBJECT_TYPES, step_environment, uniform_random_policy
    world = worlds.get(name, "missing")
    if world == "missing":
        pytest.skip(f"no {name} world shipped")
    model = suite.load("courier", "errands", task_kwargs={"n_robots": 3, "world": world}
                       ).physics.model
    for object_type, size_field in OBJECT_TYPES:
        for idx in range(getattr(model, size_field)):
            assert model.id2name(idx, object_type) != "", f"unnamed {object_type} {idx}"
    assert model.ncam >= 2
    for n in (1, 3):
        env = suite.load("courier", "errands", task_kwargs={"n_robots": n, "world": world})
        spec = env.observation_spec()
        for ts in step_environment(env, uniform_random_policy(env.action_spec(), 0)):
            obs = dict(ts.observation)
            for key, s in spec.items():
                arr = obs.pop(key)
                assert arr.shape == s.shape and arr.dtype == s.dtype and np.isfinite(arr).all()
            assert not obs
            if not ts.first():
                assert 0.0 <= ts.reward <= 1.0 and 0.0 <= ts.discount <= 1.0
        assert not env.physics.data.warning.number.any()
        first = env.reset().observation
        second = env.step(np.zeros(env.action_spec().shape)).observation
        for key in first:
            assert not np.may_share_memory(first[key], second[key]), key
            assert not np.may_share_memory(second[key], env.physics.data.sensordata), key

    def trajectory():
        env = suite.load("courier", "errands", task_kwargs={"world": world, "random": 0,
                                                           "start": "random"})
        return [ts.observation for ts in step_environment(
            env, uniform_random_policy(env.action_spec(), 0), max_steps_per_episode=20)]
    for a, b in zip(trajectory(), trajectory()):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], key)


def test_world_events_are_checked_against_the_world():
    """World events (hdca_mj.suite.events) name the world's own segments and targets."""
    env = suite.load("courier", "errands", task_kwargs={"world": "clinic", "events": [
        {"type": "hallway_blocked", "hallway": ["I03", "I13"]},
        {"type": "target_closed", "target": "pharmacy", "until": 30.0}]})
    assert env.reset().observation["refused"].shape == (1, 7)
    for events, words in (([{"type": "hallway_blocked", "hallway": ["I11", "I12"]}],
                           "not a hallway segment"),           # the clinic's closed hallway
                          ([{"type": "target_closed", "target": "payroll", "until": 5.0}],
                           "valid choices are lab")):
        with pytest.raises(ValueError, match=words):
            suite.load("courier", "errands", task_kwargs={"world": "clinic", "events": events})


def test_a_world_errand_no_task_serves_fails_at_load(tmp_path, capsys):
    """The printer world with the office domain (no task for get_printout): every run
    would fail 'errands not done'; `hdca run` says so in one line, exit 2, nothing written."""
    from hdca_mj import cli
    world = _sixth_target_world(tmp_path)
    with pytest.raises(DomainError, match="no task serves the world .*'get_printout' "
                       r"\(its targets: printer\)"):
        rollout.check_domain_world(load_domain(), world=world)
    out = tmp_path / "o"
    assert cli.main(["run", "--agent", "AR", "--start", "I12", "--world", str(world),
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "get_printout" in err
    assert not out.exists() or not any(out.iterdir())


def test_an_approach_point_beyond_the_service_radius_fails_at_load(tmp_path):
    manifest = (ASSETS / "office.world.toml").read_text()
    assert manifest.count("approach = [18.0, 3.0]") == 1
    shutil.copy(ASSETS / "office.xml", tmp_path / "office.xml")
    path = tmp_path / "far.world.toml"
    path.write_text(manifest.replace("approach = [18.0, 3.0]", "approach = [18.0, 5.0]"))
    with pytest.raises(DomainError, match=r"targets.mail_room.approach: \[18.0, 5.0\] is 2.24 m "
                       r"from the target's site \[17.0, 3.0\]; valid: within the service "
                       "radius 1.2 m"):
        rollout.check_domain_world(load_domain(), world=path)
    with pytest.raises(DomainError, match="targets.mail_room.approach"):
        rollout.run_errands(load_domain(), "AR", "I12", world=path)


def _office_copy(tmp_path, old, new):
    manifest = (ASSETS / "office.world.toml").read_text()
    assert manifest.count(old) == 1, old
    shutil.copy(ASSETS / "office.xml", tmp_path / "office.xml")
    path = tmp_path / "lie.world.toml"
    path.write_text(manifest.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, words", [
    ("I12 = [12.0, 12.0]", "I12 = [9.0, 9.0]",
     "intersections.I12: [9.0, 9.0] is not free floor"),
    ("approach = [18.0, 3.0]", "approach = [16.5, 3.0]",
     "targets.mail_room.approach: [16.5, 3.0] is not free floor"),
    ('["I00", "I01"], ["I01", "I02"]', '["I00", "I01"], ["I00", "I11"], ["I01", "I02"]',
     "hallways.segments: ['I00', 'I11'] runs into a block"),
])
def test_a_world_file_that_lies_is_refused_at_load(tmp_path, old, new, words):
    """A point or a segment in a block loads as a file (its form is right); what it means
    is checked against the MJCF's boxes, one line, before any run."""
    path = _office_copy(tmp_path, old, new)
    with pytest.raises(DomainError) as e:
        rollout.check_domain_world(load_domain(), world=path)
    assert words in str(e.value) and "\n" not in str(e.value)
