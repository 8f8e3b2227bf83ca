"""Loading and validating domain files: every bad field fails with one line naming it."""

import numpy as np
import pytest

from hdca_mj.agent.domain import DomainError, default_domain_path, load_domain


def test_default_domain_loads():
    d = load_domain()
    assert d.tasks == ("MailLetter", "RetrieveCheck", "GetPensFromSC", "GetPensFromAO",
                       "GetChild")
    assert set(d.agents) == {"AR", "ANR", "AL", "AH", "ANH", "ABI", "ANBI"}
    k = d.coefficients
    assert np.all(k.sigma[~np.eye(5, dtype=bool)] < 0)     # every intention inhibits every other
    assert np.all(np.diag(k.belief) < 0)                   # "done" inhibits its intention
    sc, ao = d.tasks.index("GetPensFromSC"), d.tasks.index("GetPensFromAO")
    gp = d.desires.index("getPens")
    assert k.desire[sc, gp] > 0 and k.desire[ao, gp] > 0   # getPens excites both
    assert k.redundancy[sc, ao] == k.redundancy[ao, sc] == 1 and k.redundancy.sum() == 2


def _write(tmp_path, text, old, new):
    assert old in text, old
    p = tmp_path / "domain.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,field", [
    ("[coefficients.intention_intention]\nvalue = ", "[coefficients.intention_intention]\n"
     "rows = { GetChild = { MailLetter = 0.2 } }\nvalue = ", "coefficients.intention_intention"),
    ("[coefficients.intention_intention]\nvalue = ", "[coefficients.intention_intention]\n"
     "rows = { Nap = { MailLetter = -0.2 } }\nvalue = ", "coefficients.intention_intention.rows.Nap"),
    ("MailLetter    = { value = 9.0,", "MailLetter    = { value = 12.0,", "initial.intentions.MailLetter"),
    (f"gamma = {{ value = {load_domain().param('learning', 'gamma'):g},", "gamma = { value = 1.0,",
     "learning.gamma"),
    ('desire = "getPens"', 'desire = "getCoffee"', "tasks.GetPensFromSC.desire"),
    ("[desires]", "[surprise]\nx = 1\n[desires]", "surprise"),
    ("[coefficients.desire_trigger]\nvalue = 1", "[coefficients.desire_trigger]\nvalue = 0.5",
     "coefficients.desire_trigger"),
    ("[agents.AR]\ndeliberation = true", "[agents.AR]\ndeliberation = false", "agents.AR"),
    ('sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]', 'pairs = [["GetPensFromSC", "Nap"]]',
     "redundancy.pairs[0]"),
    ('sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]', 'sets = [{ name = "pens", tasks = ["GetPensFromSC", "Nap"] }]',
     "redundancy.sets[0]"),
    ('sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]', 'sets = [{ name = "", tasks = ["GetPensFromSC", "GetPensFromAO"] }]',
     "redundancy.sets[0].name"),
    ('sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]', 'sets = [{ name = "p", task = ["GetPensFromSC", "GetPensFromAO"] }]',
     "redundancy.sets[0].task"),
    ('abbreviation = "ML"', 'abbreviation = 3', "tasks.MailLetter.abbreviation"),
])
def test_bad_fields_fail_with_one_line_naming_the_field(tmp_path, old, new, field):
    text = default_domain_path().read_text()
    with pytest.raises(DomainError) as e:
        load_domain(_write(tmp_path, text, old, new))
    message = str(e.value)
    assert field in message and "\n" not in message


def test_overrides_merge_and_are_validated():
    d = load_domain(overrides={"initial": {"intentions": {"GetChild": 6.5}}})
    assert d.initial_intentions[d.tasks.index("GetChild")] == 6.5
    with pytest.raises(DomainError, match="initial.intentions.Nap"):
        load_domain(overrides={"initial": {"intentions": {"Nap": 1.0}}})
    with pytest.raises(DomainError, match="outside"):
        load_domain(overrides={"initial": {"intentions": {"GetChild": -11.0}}})


def test_missing_file_is_a_domain_error(tmp_path):
    with pytest.raises(DomainError, match="no such"):
        load_domain(tmp_path / "nope.toml")


def test_every_parameter_has_unit_and_reason():
    for p in load_domain().all_parameters():
        assert p.unit and len(p.why) > 10, p.name


def test_redundancy_sets_and_tasks_have_names_for_records():
    office, clinic = load_domain(), load_domain("tasks/clinic_rounds.toml")
    assert office.redundancy_set_names == ("pens",)
    assert [office.abbreviation(t) for t in office.tasks] == ["ML", "RC", "SC", "AO", "GC"]
    assert clinic.redundancy_set_names == ("supplies", "coffee")


def test_an_unnamed_set_is_named_by_its_tasks_abbreviations(tmp_path):
    text = default_domain_path().read_text()
    d = load_domain(_write(tmp_path, text,
                           'sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]',
                           'sets = [["GetPensFromSC", "GetPensFromAO"]]'))
    assert d.redundancy_set_names == ("SC/AO",)
    assert d.abbreviation("Nap") == "Nap"
