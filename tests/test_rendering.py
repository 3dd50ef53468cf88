"""Recorder, replay and the record/replay commands end to end."""

from __future__ import annotations

import numpy as np
import pytest

import dwenv
from dwenv.baselines.flocking import NavigationPolicy
from dwenv.cli import main
from dwenv.policy import acceleration_to_action, run_parallel
from dwenv.rendering.recorder import EpisodeRecorder, replay


def test_record_and_replay_gif(tmp_path, capsys, monkeypatch):
    npz = tmp_path / "ep.npz"
    assert main(["record", "--scenario", "fig4", "--max-time", "1.0", "--out", str(npz)]) == 0
    data = np.load(npz)
    assert data["pos"].shape == (101, 2, 3)  # reset + 100 steps of the 1 s limit
    gif = tmp_path / "ep.gif"
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renders = []
    real_draw = FigureCanvasAgg.draw

    def counted(canvas):
        renders.append(1)
        return real_draw(canvas)

    monkeypatch.setattr(FigureCanvasAgg, "draw", counted)
    assert main(["replay", str(npz), "--out", str(gif), "--every", "25"]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 5
    assert len(renders) == 5  # each frame rendered once, by the writer
    # jet hits are kept as (step, i, j) rows (an (N, N) matrix a step is 1 MB at N = 1000);
    # a recording from before, with the matrix, replays to the same frames
    assert "in_jet" not in data.files and data["jet_pairs"].shape[1] == 3
    pairs = data["jet_pairs"]
    assert len(pairs) > 0 and np.all(np.diff(pairs[:, 0]) >= 0)  # Fig. 4: 0 over 1
    assert set(map(tuple, pairs[:, 1:])) == {(0, 1)}
    dense = np.zeros((len(data["t"]), 2, 2), dtype=bool)
    dense[pairs[:, 0], pairs[:, 1], pairs[:, 2]] = True
    old = tmp_path / "old.npz"
    np.savez_compressed(old, in_jet=dense,
                        **{k: data[k] for k in data.files if k != "jet_pairs"})
    replay(old, tmp_path / "old.gif", every=25, progress=False)
    assert (tmp_path / "old.gif").read_bytes() == gif.read_bytes()
    with pytest.raises(ValueError, match=r"must end in .gif or .mp4"):
        replay(npz, tmp_path / "ep.avi")


def test_replay_refuses_what_is_no_recording_before_it_renders(tmp_path, capsys, monkeypatch):
    (tmp_path / "text.npz").write_text("not an archive")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    np.save(tmp_path / "bare.npy", np.zeros(2))
    for name, reason in (("text.npz", "not an .npz archive of arrays"),
                         ("other.npz", "it lacks ['meta', 't', 'pos', 'att', 'goal', "
                                       "'dw_lin']"),
                         ("bare.npy", "one array, not an .npz")):
        assert main(["replay", str(tmp_path / name), "--out", str(tmp_path / "x.gif")]) == 2
        err = capsys.readouterr().err
        assert f"not a dwenv recording ({reason}); record one with dwenv record" in err
    assert not (tmp_path / "x.gif").exists()
    # an .mp4 where ffmpeg is missing is refused by its name, before any frame
    from matplotlib import animation

    monkeypatch.setattr(animation.FFMpegWriter, "isAvailable", classmethod(lambda cls: False))
    with pytest.raises(ValueError, match=r"out = '.*ep\.mp4': writing \.mp4 needs ffmpeg"):
        replay(tmp_path / "text.npz", tmp_path / "ep.mp4")


def test_recorder_needs_frames(tmp_path):
    rec = EpisodeRecorder(dwenv.EnvConfig())
    with pytest.raises(ValueError, match="nothing recorded"):
        rec.save(tmp_path / "x.npz")


def test_navigation_policy_through_the_adapter_reaches_goals():
    env = dwenv.parallel_env(start=[[0, 0, 1.0]], goal=[[1.5, 0.5, 1.4]], max_time=10.0)
    stats = run_parallel(NavigationPolicy(), env, seed=0)
    assert stats["success"] and 2.0 < stats["transition_time"] < 6.0


def test_acceleration_to_action_inverts_the_command():
    from dwenv.core.engine import command_from_action

    cfg = dwenv.EnvConfig()
    s = dwenv.core.reset(cfg, [np.random.default_rng(0)])
    acc = np.random.default_rng(1).uniform(-8, 8, size=(1, 20, 3))
    act = acceleration_to_action(cfg, acc)
    assert np.abs(act).max() <= 1.0
    cmd = command_from_action(cfg, s.uav, act)
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    np.testing.assert_allclose(cmd, acc * np.minimum(1, cfg.a_max / norm))
    with pytest.raises(ValueError, match="action_type = 'velocity'"):
        acceleration_to_action(cfg.replace(action_type="velocity"), acc)


def test_frames_are_readable_sized_and_marked(monkeypatch):
    from dwenv.rendering.viewer import Frame, Viewer

    with pytest.warns(UserWarning, match=r"touch .*: they collide in the first step"):
        env = dwenv.parallel_env(start=[[0, 0, 1.0], [0.1, 0, 1.0]],
                                 goal=[[0, 0, 1.0], [2, 0, 1.0]], render_mode="rgb_array",
                                 max_time=0.5)  # a planted collision, to draw its marks
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (720, 1280, 3)  # 1280 x 720 by default
    # the two UAVs touch at once: a collided frame differs from a clean one (red marks)
    env.step({a: np.zeros(3) for a in env.agents})
    state = env.core_state
    assert state.collided[0].all() and state.hovering[0].tolist() == [True, False]
    v = Viewer(env.config)
    marked = v.draw_frame(Frame.from_state(state, 0))
    clean = v.draw_frame(Frame(t=0.0, pos=state.uav.pos[0], att=state.uav.att[0],
                               goal=state.goal[0], dw_lin=state.dw_lin[0],
                               in_jet=state.in_jet[0], trail=state.uav.pos[0][None],
                               hovering=state.hovering[0]))
    red = lambda im: ((im[..., 0] > 200) & (im[..., 1] < 60) & (im[..., 2] < 60)).sum()  # noqa: E731
    assert red(marked) > red(clean) + 100
    v.close()
    # human mode without a display says what to do instead
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    human = dwenv.parallel_env(render_mode="human", max_time=0.1)
    with pytest.raises(RuntimeError, match=r"render_mode='human' needs a display.*rgb_array"):
        human.reset(seed=0)


class FakeClock:
    """A wall clock that advances only when slept on or told to (a frame's cost)."""

    def __init__(self):
        self.now = 0.0
        self.slept = 0.0

    def __call__(self):
        return self.now

    def sleep(self, s):
        assert s >= 0
        self.now += s
        self.slept += s


def test_pacer_holds_a_fast_simulation_to_real_time():
    """Steps that cost nothing: the pacer sleeps each step's dt and draws at fps."""
    from dwenv.rendering.pacing import RealTimePacer

    clock = FakeClock()
    pacer = RealTimePacer(25, clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    drawn = [k for k in range(1, 201) if pacer.due(k * 0.01)]
    assert clock.now == pytest.approx(2.0)  # 2 s simulated took 2 s of wall time
    assert len(drawn) == 50 and pacer.dropped == 0  # 25 frames per simulated second
    assert drawn[:3] == [4, 8, 12]


def test_pacer_drops_frames_when_drawing_is_slow_but_keeps_real_time():
    """A frame costs 0.1 s: the pacer drops frames rather than play in slow motion."""
    from dwenv.rendering.pacing import RealTimePacer

    clock = FakeClock()
    pacer = RealTimePacer(25, clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    for k in range(1, 1001):
        t = k * 0.01
        if pacer.due(t, last=k == 1000):
            clock.now += 0.1  # the frame's cost
        assert pacer.lag(t) <= 0.04 + 0.1 + 1e-9  # behind by at most a period and a frame
    assert clock.now == pytest.approx(10.0, abs=0.14 + 1e-9)  # 10 s simulated: 10 s wall + lag
    # at most one frame per 0.1 s of wall time, plus the first and the last
    assert 80 <= pacer.drawn <= 102 and pacer.dropped > 0


def test_pacer_refuses_a_bad_fps():
    from dwenv.rendering.pacing import RealTimePacer

    with pytest.raises(ValueError, match="fps = 0"):
        RealTimePacer(0)


@pytest.mark.parametrize("n, area", [(2, 1.0), (20, 1.0), (500, 0.2)])
def test_marker_areas_shrink_in_large_fleets(n, area):
    """Markers keep their 20-UAV sizes up to 20 UAVs and shrink as sqrt(20 / N) beyond, so
    that a swarm's marks do not cover it."""
    from matplotlib.collections import PathCollection

    from dwenv.rendering.viewer import Frame, Viewer

    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 10, size=(n, 3))
    frame = Frame(t=1.0, pos=pos, att=np.zeros((n, 2)), goal=pos + 1.0,
                  dw_lin=np.zeros((n, 3)), in_jet=np.zeros((0, 2), dtype=int), trail=pos[None],
                  hovering=np.zeros(n, bool), arrived=np.zeros(n, bool),
                  collided=np.ones(n, bool), done=True)
    v = Viewer(shape=None)
    assert v.draw_frame(frame, render=False) is None
    sizes = sorted(float(c.get_sizes()[0]) for c in v.ax.collections
                   if isinstance(c, PathCollection))
    np.testing.assert_allclose(sizes, np.array([22.0, 220.0, 260.0]) * area)
    v.close()
