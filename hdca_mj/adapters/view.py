"""`hdca view`: dm-control's interactive viewer with HDCA agents driving the couriers.

The viewer (`dm_control.viewer`) needs a window: MUJOCO_GL=glfw (MuJoCo's default, which
`hdca_mj` keeps wherever there is a display) and a display (a desktop, or `xvfb-run`). Its
status panel (F2) is joined by the agents' status (top left): per courier the agent kind, its
current task and the tasks done with their times. Space pauses, Backspace restarts (the
agents reset), F1 shows the viewer's keys. The simulation starts running.
"""
from __future__ import annotations

import os
import sys
from typing import Callable, Mapping, Sequence

import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco is imported)


def check_display() -> None:
    """A one-line ValueError where the viewer cannot open a window."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError("no display (DISPLAY is not set): run hdca view on a desktop or "
                         "under xvfb-run; headless, use hdca video")
    gl = os.environ.get("MUJOCO_GL", "glfw").lower()
    if gl != "glfw":
        raise ValueError(f"MUJOCO_GL={gl}: the viewer opens a window and needs MUJOCO_GL=glfw "
                         "(or unset, with a display); headless, use hdca video")
    platform = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    if platform in ("egl", "osmesa"):
        raise ValueError(f"PYOPENGL_PLATFORM={platform}: the viewer's window needs PyOpenGL's "
                         "default platform; unset PYOPENGL_PLATFORM")
    _check_window_system()


def _check_window_system() -> None:
    """GLFW must reach the display (an X server at DISPLAY, or Wayland): checked before any
    training, so that a display nobody answers is one line, not a traceback after it."""
    try:
        import glfw
    except ImportError:              # dm_control's viewer brings it; without it, it says so
        return
    reporting = getattr(glfw, "ERROR_REPORTING", None)
    glfw.ERROR_REPORTING = "ignore"  # the failure is reported below, in one line
    try:
        ok = glfw.init()
    finally:
        glfw.ERROR_REPORTING = reporting
    if not ok:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise ValueError(f"cannot open the display {where!r} (no window system answers): "
                         "start one, run under xvfb-run, or headless use hdca video")
    # Left initialised: MuJoCo's GLFW backend may have initialised it already, and the
    # viewer uses it next (terminating it here would pull it from under them).


def launch(domain, kinds: Sequence[str], start, learned: Sequence[Mapping | None] | None = None,
           time_limit: float = 150.0, start_yaw: float = 0.0, width: int = 1024,
           height: int = 768, progress: Callable[[str], None] = print, world=None) -> None:
    """Opens the viewer on the office with `kinds` (1-3) as couriers from `start`; returns
    when the window is closed. `learned`: per agent its learned coefficients (None for a
    kind that learns nothing; `hdca_mj.harness.learned_per_agent` gives them)."""
    check_display()
    from dm_control.viewer import application, views

    from hdca_mj import suite
    from hdca_mj.adapters import policy as policies

    kinds = list(kinds)
    env = suite.load("courier", "errands", task_kwargs={
        "start": start, "n_robots": len(kinds), "start_yaw": start_yaw,
        "time_limit": time_limit, "terminate_when_done": False,
        "control_timestep": domain.param("cognition", "dt"), "world": world})
    per_agent = list(learned) if learned is not None else [None] * len(kinds)
    by_kind = {kind: c for kind, c in zip(kinds, per_agent) if c is not None}
    policy = policies.HDCAPolicy(domain, kinds, env, by_kind)
    announced = []

    def run(timestep):
        action = policy(timestep)
        if not announced:
            announced.append(True)
            progress(f"viewer: policy running ({', '.join(kinds)} from {start}); "
                     + " | ".join(policy.status()))
        return action

    run.reset = policy.reset

    class _AgentStatus(views.ColumnTextModel):
        def get_columns(self):
            return [(line.split(":", 1)[0], line.split(":", 1)[1].strip())
                    for line in policy.status()]

    class _Application(application.Application):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            # The agents' status beside the viewer's own; the simulation starts unpaused.
            self._viewer_layout.add(views.ColumnTextView(_AgentStatus()),
                                    views.PanelLocation.TOP_LEFT)
            self._pause_subject.toggle()

    app = _Application(title=f"hdca view: {', '.join(kinds)} from {start}", width=width,
                       height=height)
    app.launch(environment_loader=env, policy=run)
