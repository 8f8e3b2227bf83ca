"""The README's Python examples run as written (the README's prose is not test data: the
generated documentation pages are checked in tests/test_docs.py)."""
import re

import pytest
import subprocess
import sys
from pathlib import Path

from hdca_mj.agent.domain import load_domain

README = Path(__file__).resolve().parents[1] / "README.md"


# The viewer needs a display: in this test `dm_control.viewer.launch` is a stand-in that runs
# the policy as the viewer's runtime does (a TimeStep in, an action out, every step, a restart
# after the last). The real viewer runs under Xvfb in tests/test_view.py.
VIEWER_STANDIN = '''
import sys, types
import dm_control

def _launch(env, policy=None, **kwargs):
    ts, steps, firsts = env.reset(), 0, 0
    for _ in range(40):
        firsts += ts.first()
        action = policy(ts)
        ts = env.reset() if ts.last() else env.step(action)
        steps += 1
    moved = [a.time > 0 and a.mode is not None for a in policy.agents]
    print(f"viewer stand-in: {steps} steps, agents moving {moved}")

_viewer = types.ModuleType("dm_control.viewer")
_viewer.launch = _launch
sys.modules["dm_control.viewer"] = _viewer
dm_control.viewer = _viewer
'''


def python_examples() -> list[str]:
    text = README.read_text()
    start = text.index("## Python API")
    section = text[start:text.index("\n## ", start + 1)]
    return re.findall(r"```python\n(.*?)```", section, re.S)


@pytest.mark.slow
def test_every_python_example_runs(tmp_path):
    blocks = python_examples()
    assert len(blocks) == 6   # own controller, agent in the loop, trace, viewer, gym, pettingzoo
    script = VIEWER_STANDIN + "\n".join(blocks)
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    mailed = re.search(r"letter mailed at ([0-9.]+) s", out)
    assert mailed and 10 < float(mailed.group(1)) < 40
    # The agent in the user's loop does what a rollout does (the last completion included).
    from hdca_mj import rollout
    rec = rollout.run_errands(load_domain(), "AR", "I12")[0].record
    assert rec["status"] == "completed"
    assert f"{rec['sequence']} {rec['completion_time_s']}" in out
    assert re.search(r"I.GetPensFromAO peaks at ([0-9.]+)", out)
    assert (tmp_path / "ar_trace.png").read_bytes()[:4] == b"\x89PNG"
    assert "viewer stand-in: 40 steps, agents moving [True, True, True]" in out
    assert "(480, 640, 3)" in out
    assert f"pettingzoo {rec['sequence']}" in out
