"""Time limits from the world (`--time-limit auto`, hdca_mj.time_limit)."""
from __future__ import annotations

import math

import pytest

from hdca_mj import cli, rollout, time_limit
from hdca_mj.agent.domain import load_domain


def test_auto_limit_is_the_route_through_the_errands_at_cruise_speed():
    domain, m = load_domain(), rollout.world_physics("office").world_map()
    p = time_limit.parameters()
    start = rollout.start_xy("I00", "office")
    limit = time_limit.auto_limit(domain, m, start)
    # I00 -> mail room -> payroll -> supply cabinet -> admin office -> child pickup.
    assert limit.route_m == pytest.approx(89.0)
    assert limit.seconds == math.ceil(p["factor"] * 89.0 / domain.param("navigation", "speed")
                                      + p["margin"])
    assert time_limit.resolve(150.0, domain, "office", "I00") == (150.0, None)
    seconds, line = time_limit.resolve("auto", domain, "office", "I00")
    assert seconds == limit.seconds and line.startswith("time limit auto: ")


def test_time_limit_file_errors_name_the_field(monkeypatch, tmp_path):
    bad = tmp_path / "time_limit.toml"
    monkeypatch.setattr(time_limit, "time_limit_file", lambda: bad)
    for text, field in [('[time_limit]\nfactor = { value = 0.0, unit = "1", why = "x" }\n'
                         'margin = { value = 1.0, unit = "s", why = "x" }\n', "time_limit.factor"),
                        ('[time_limit]\nfactor = { value = 2.0, unit = "1", why = "x" }\n'
                         'margin = { value = 1.0, unit = "min", why = "x" }\n', "time_limit.margin"),
                        ('[time_limit]\nspeed = 1\n', "time_limit.speed"),
                        ('[limits]\n', "[time_limit]")]:
        bad.write_text(text)
        time_limit._raw.cache_clear()
        with pytest.raises(time_limit.TimeLimitError, match=field.replace("[", r"\[")) as e:
            time_limit.parameters()
        assert "\n" not in str(e.value) and str(bad) in str(e.value)
    time_limit._raw.cache_clear()


def test_time_limit_option_takes_seconds_or_auto(capsys, tmp_path):
    capsys.readouterr()
    assert cli.main(["run", "--agent", "AR", "--time-limit", "soon", "--out",
                     str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--time-limit" in err and "auto" in err and "\n" not in err
