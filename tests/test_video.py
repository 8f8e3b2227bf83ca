"""The three-courier video: frame count, duration, size, content, and bad sizes."""
import imageio_ffmpeg
import numpy as np
import pytest

from hdca_mj.outputs import video
from hdca_mj.agent.domain import load_domain

FPS, W, H, T = 20, 320, 240, 4.0


@pytest.fixture(scope="module")
def domain():
    return load_domain()


@pytest.fixture(scope="module")
def short_video(tmp_path_factory, domain):
    path = tmp_path_factory.mktemp("video") / "short.mp4"
    results = video.record(domain, ["AR", "ANR"], "I12", path, time_limit=T, fps=FPS,
                           width=W, height=H)
    return path, results


def _frames(path, wanted):
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    out = {}
    for i, buf in enumerate(gen):
        if i in wanted:
            out[i] = np.frombuffer(buf, dtype=np.uint8).reshape(h, w, 3).copy()
        if i >= max(wanted):
            break
    gen.close()
    return meta, out


def test_frame_count_and_duration(short_video):
    path, results = short_video
    assert [r.record["agent"] for r in results] == ["AR", "ANR"]
    assert all(r.record["status"] == "timeout" for r in results)
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    # A frame every 1/fps simulated s from t = 0 to t = T inclusive, then 1 s of the end.
    expected = int(round(T * FPS)) + 1 + FPS
    assert n == expected
    assert secs == pytest.approx(expected / FPS, abs=0.06)


def test_size_and_content(short_video):
    path, _ = short_video
    meta, frames = _frames(path, {0, 40, 80, 100})
    assert tuple(meta["size"]) == (W, H)
    assert meta["fps"] == pytest.approx(FPS)
    for f in frames.values():
        assert f.std() > 10.0                 # not blank
    assert np.abs(frames[0].astype(int) - frames[80].astype(int)).mean() > 0.5
    # The hold at the end repeats the final frame (lossy codec: nearly alike).
    assert np.abs(frames[80].astype(int) - frames[100].astype(int)).mean() < 2.0
    # Map on the left, the light panel on the right.
    assert frames[40][:, -W // 4:].mean() > frames[40][:H // 2, :W // 2].mean()


def test_atomic_write_leaves_no_temp(short_video):
    path, _ = short_video
    assert [p.name for p in path.parent.iterdir()] == [path.name]


@pytest.mark.parametrize("width,height", [(321, 240), (320, 241), (0, 240), (200, 240)])
def test_bad_size_is_value_error(tmp_path, domain, width, height):
    with pytest.raises(ValueError, match="width|height"):
        video.record(domain, ["AR"], "I12", tmp_path / "bad.mp4", time_limit=1.0,
                     width=width, height=height)
    assert not list(tmp_path.iterdir())


def test_bad_fps_and_agents(tmp_path, domain):
    with pytest.raises(ValueError, match="fps"):
        video.record(domain, ["AR"], "I12", tmp_path / "bad.mp4", time_limit=1.0, fps=0)
    with pytest.raises(ValueError, match="agent"):
        video.record(domain, ["AR"] * 4, "I12", tmp_path / "bad.mp4", time_limit=1.0)


def test_learned_agent_and_seed(tmp_path, domain):
    from hdca_mj.agent.learning import learned_dict
    learned = learned_dict(domain, domain.coefficients.copy(), ["hebbian", "bi"], {})
    path = tmp_path / "al.mp4"
    results = video.record(domain, ["AL"], "I00", path, learned=learned, time_limit=1.0,
                           fps=10, width=160, height=120, seed=3)
    assert results[0].record["agent"] == "AL"
    n, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == 10 + 1 + 10


def test_the_panel_lists_any_number_of_done_tasks(domain):
    """Three couriers (the smallest blocks) with 12 tasks done each: the done list ends with
    the latest task and counts the earlier ones, never drawing past its courier's block."""
    import numpy as np
    from hdca_mj import rollout
    from hdca_mj.outputs import video
    world_map = rollout.world_physics(None).world_map()
    agents = [rollout.make_agent(domain, "ANR", world_map, courier=k) for k in range(3)]
    names = list(domain.tasks) * 3
    drawn = []
    for a in agents:
        a.completed = [(names[j], 5.0 * (j + 1)) for j in range(12)]
    panel = video._Panel(640, 480, agents, domain)
    frame = np.zeros((480, 640, 3), dtype=np.uint8)
    original = panel.text.draw

    def spy(img, x, y, text, *args, **kwargs):
        drawn.append((y, text))
        return original(img, x, y, text, *args, **kwargs)

    panel.text.draw = spy
    panel.draw(frame, 60.0, agents)
    for k in range(3):
        top, bottom = panel._block_y(k), panel._block_y(k) + panel.block_h
        done = [t for y, t in drawn if top <= y < bottom
                and (t.endswith(" earlier") or any(t.startswith(n + " ") for n in names))]
        assert any(t.endswith("earlier") for t in done), done
        assert any(t.startswith(names[11]) for t in done), done
    assert all(y + panel.done_row_h <= 480 for y, _ in drawn)
