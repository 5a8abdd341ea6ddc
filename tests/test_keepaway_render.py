"""Tests of keepaway_lite.keepaway.draw and .animate: drawn artists, labels, animation, GIF, recording.

The drawing tests use hand-made frames (a stand-in with the Frame attributes);
the recording tests run the real simulator and are skipped until it exists.
"""
from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from keepaway_lite.keepaway import animate as animation
from keepaway_lite.keepaway import draw
from keepaway_lite.keepaway.env import Frame


def StandInFrame(keepers, takers, ball, ball_vel, keeper_angles, taker_angles, holder, pass_target,
                 field_length: float = 25.0, field_width: float = 25.0, cycle: int = 0, episode: int = 0) -> Frame:
    """A hand-made env.Frame (positional as the dataclass, the field and counters defaulted)."""
    return Frame(keepers, takers, ball, ball_vel, keeper_angles, taker_angles, holder, pass_target,
                 field_length, field_width, cycle, episode)


def make_frame(n: int = 3, m: int = 2, *, holder: int | None = 0, pass_target: int | None = None,
               cycle: int = 7, shift: float = 0.0) -> Frame:
    rng = np.random.default_rng(n * 10 + m)
    keepers = rng.uniform(-10, 10, size=(n, 2)) + shift
    takers = rng.uniform(-10, 10, size=(m, 2)) - shift
    ball = keepers[holder] + 0.5 if holder is not None else np.array([0.5, -0.5]) + shift
    return StandInFrame(keepers, takers, ball, np.zeros(2), rng.uniform(-180, 180, n),
                        rng.uniform(-180, 180, m), holder, pass_target, cycle=cycle)


def visible(ax, gid: str) -> list:
    artists = list(ax.patches) + list(ax.lines) + list(ax.texts)
    return [a for a in artists if a.get_gid() == gid and a.get_visible()]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.mark.parametrize("n,m", [(3, 2), (4, 3), (5, 4)])
def test_draw_frame_has_one_patch_per_player_and_a_holder_ring(n, m):
    ax = draw.draw_frame(make_frame(n, m, holder=1))
    assert len(visible(ax, "keeper")) == n
    assert len(visible(ax, "taker")) == m
    assert len(visible(ax, "keeper-kickable")) == n
    assert len(visible(ax, "taker-kickable")) == m
    assert len(visible(ax, "keeper-heading")) == n
    assert len(visible(ax, "ball")) == 1
    assert len(visible(ax, "holder")) == 1
    assert visible(ax, "holder")[0].center == pytest.approx(tuple(make_frame(n, m, holder=1).keepers[1]))
    assert visible(ax, "pass") == []


def test_pass_arrow_only_while_a_pass_is_in_flight():
    f = make_frame(holder=None, pass_target=2)
    ax = draw.draw_frame(f)
    assert len(visible(ax, "pass")) == 1
    assert visible(ax, "holder") == []
    arrow = visible(ax, "pass")[0]
    start, end = arrow._posA_posB
    assert start == pytest.approx(tuple(f.ball))
    # the head stops at the edge of the target's drawn body
    dist = np.hypot(*(np.asarray(end) - f.keepers[2]))
    assert dist == pytest.approx(draw.PLAYER_RADIUS, abs=1e-9)


def test_frameplot_update_hides_the_arrow_when_the_pass_is_received():
    _fig, ax = plt.subplots()
    plot = draw.FramePlot(ax, make_frame(holder=None, pass_target=1))
    assert len(visible(ax, "pass")) == 1
    plot.update(make_frame(holder=1))
    assert visible(ax, "pass") == []
    assert len(visible(ax, "holder")) == 1
    with pytest.raises(ValueError, match="frame must have 3 keepers and 2 takers, got 4 and 3"):
        plot.update(make_frame(4, 3))


def test_no_kickable_circles_or_labels_when_turned_off():
    ax = draw.draw_frame(make_frame(), kickable=False, labels="none", title=False)
    assert visible(ax, "keeper-kickable") == [] and visible(ax, "taker-kickable") == []
    assert visible(ax, "keeper-label") == []
    assert ax.get_title() == ""


def test_state_labels_follow_the_state_variable_order():
    keepers = np.array([[5.0, 5.0], [0.0, 0.0], [1.0, 0.0], [-8.0, 0.0]])
    takers = np.array([[9.0, 0.0], [0.0, 2.0]])
    f = StandInFrame(keepers, takers, np.array([0.3, 0.0]), np.zeros(2), np.zeros(4), np.zeros(2),
                     holder=1, pass_target=None)
    korder, torder = draw.state_order(f)
    assert korder.tolist() == [1, 2, 0, 3]  # K1 = holder, then by distance to K1
    assert torder.tolist() == [1, 0]
    klab, tlab = draw.player_labels(f, "state")
    assert klab == ["K3", "K1", "K2", "K4"] and tlab == ["T2", "T1"]
    assert draw.player_labels(f, "physical") == (["k0", "k1", "k2", "k3"], ["t0", "t1"])
    ax = draw.draw_frame(f)
    assert sorted(t.get_text() for t in visible(ax, "keeper-label")) == ["K1", "K2", "K3", "K4"]
    # nobody holding: K1 is the keeper closest to the ball
    loose = StandInFrame(keepers, takers, np.array([-7.5, 0.0]), np.zeros(2), np.zeros(4),
                         np.zeros(2), holder=None, pass_target=None)
    assert draw.state_order(loose)[0][0] == 3
    with pytest.raises(ValueError, match="labels must be one of"):
        draw.player_labels(f, "K")


def test_caption_names_time_holder_and_pass():
    assert draw.frame_caption(make_frame(holder=0, cycle=37)) == "episode 0 | cycle 37 (3.7 s) | K1 holds the ball"
    cap = draw.frame_caption(make_frame(holder=None, pass_target=2), labels="physical")
    assert cap.endswith("pass to k2")


def test_draw_trails_draws_one_path_per_player_and_the_ball():
    frames = [make_frame(shift=0.1 * k) for k in range(5)]
    ax = draw.draw_trails(frames)
    assert len(visible(ax, "keeper-trail")) == 3
    assert len(visible(ax, "taker-trail")) == 2
    assert len(visible(ax, "ball-trail")) == 1
    with pytest.raises(ValueError, match="frames must hold at least 1 frame, got 0"):
        draw.draw_trails([])


def test_save_gif_writes_one_gif_frame_per_frame(tmp_path):
    from PIL import Image

    frames = [make_frame(holder=None if k % 3 else 0, pass_target=1 if k % 3 else None,
                         cycle=k, shift=0.3 * k) for k in range(6)]
    path = animation.save_gif(frames, tmp_path / "episode.gif", fps=10, dpi=40)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(frames)
        assert im.info.get("duration") == 100  # ms per frame at 10 fps
    # an animation object is accepted too
    path2 = animation.save_gif(animation.animate(frames[:3], dpi=40), tmp_path / "a.gif", fps=5)
    with Image.open(path2) as im:
        assert im.n_frames == 3


def embedded_frames(text):
    """The images of a jshtml player, decoded (their lines end in a backslash inside the JS string)."""
    import base64
    import io
    import re

    from PIL import Image

    found = re.findall(r"data:image/png;base64,((?:[A-Za-z0-9+/=]|\\\n)+)", text)
    return [Image.open(io.BytesIO(base64.b64decode(b.replace("\\\n", "")))) for b in found]


def test_to_jshtml_embeds_every_frame_with_a_palette_and_fetches_nothing():
    frames = [make_frame(cycle=k, shift=0.2 * k) for k in range(4)]
    anim = animation.animate(frames, dpi=30)
    html = animation.to_jshtml(anim)
    text = getattr(html, "data", html)  # IPython's HTML, or the str itself without IPython
    assert "<script" in text and text.count("data:image/png;base64") == len(frames)
    images = embedded_frames(text)
    assert len(images) == len(frames)
    for im in images:  # an adaptive palette of at most JSHTML_COLORS colours, the frame's size
        assert im.mode == "P" and len(im.getcolors(256)) <= animation.JSHTML_COLORS
        assert im.size == images[0].size
    # nothing from the network: no stylesheet, no Font Awesome icon, every button a character
    assert "://" not in text and "<link" not in text and 'class="fa' not in text
    for glyph in animation.PLAYER_GLYPHS.values():
        assert glyph in text
    # the same animation gives the same bytes; colors=None keeps matplotlib's RGBA frames, larger
    again = animation.to_jshtml(anim)
    assert getattr(again, "data", again) == text
    plain = animation.to_jshtml(anim, colors=None)
    plain = getattr(plain, "data", plain)
    assert {im.mode for im in embedded_frames(plain)} == {"RGBA"} and len(plain) > len(text)
    with pytest.raises(ValueError, match="colors must be"):
        animation.to_jshtml(anim, colors=1)


def test_offline_player_drops_the_stylesheet_and_names_an_icon_it_does_not_know():
    html = '<link rel="stylesheet"\nhref="https://maxcdn.example/font-awesome/4.4.0/css/x.css">\n<i class="fa fa-play"></i>'
    assert animation.offline_player(html) == animation.PLAYER_GLYPHS["fa fa-play"]
    assert animation.offline_player('<b><i class="fa fa-rocket fa-spin"></i></b>') == "<b>rocket</b>"
    assert animation.offline_player('<i class="fa fa-rocket"></i>') == "rocket"


def test_animate_validates_its_input():
    with pytest.raises(ValueError, match="frames must hold at least 1 frame, got 0"):
        animation.animate([])
    with pytest.raises(ValueError, match="captions must have one entry per frame"):
        animation.animate([make_frame()], captions=["a", "b"])


def test_frame_png_is_a_png():
    data = animation.frame_png(make_frame(), dpi=30)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"


class FakeEnv:
    """Just the stepping protocol: begin_episode, step_cycle, frame; ends after 5 cycles."""

    def __init__(self) -> None:
        self.cycle = 0

    def begin_episode(self, agents) -> None:
        self.cycle = 0

    def step_cycle(self) -> bool:
        self.cycle += 1
        return self.cycle >= 5

    def frame(self) -> Frame:
        return make_frame(cycle=self.cycle)


def test_record_episode_follows_the_stepping_protocol():
    frames = animation.record_episode(FakeEnv(), agents=None)
    assert [f.cycle for f in frames] == [0, 1, 2, 3, 4, 5]
    assert [f.cycle for f in animation.record_episode(FakeEnv(), None, every=2)] == [0, 2, 4, 5]
    assert [f.cycle for f in animation.record_episode(FakeEnv(), None, max_cycles=3)] == [0, 1, 2, 3]


def test_watch_widget_builds_with_a_stand_in_recorder():
    pytest.importorskip("ipywidgets")
    calls = []

    def record(task, field, policy, seed, max_cycles):
        calls.append((task, field, policy, seed, max_cycles))
        return [make_frame(cycle=k, shift=0.2 * k) for k in range(4)]

    try:
        panel = animation.watch_widget(record=record, max_cycles=50)
    except ModuleNotFoundError as exc:  # the simulator's policies are not there yet
        pytest.skip(f"simulator not available: {exc}")
    assert calls == [("3v2", 25.0, "hand-coded", 0, 50)]
    _controls, player, image, status = panel.children
    slider = player.children[1]
    assert slider.max == 3
    assert image.value[:8] == b"\x89PNG\r\n\x1a\n"
    slider.value = 2  # drawing another frame
    assert "4 frames" in status.value
    with pytest.raises(ValueError, match="task must be one of"):
        animation.watch_widget(task="2v1", record=record)


# --------------------------------------------------------------------------- the real simulator
def _env_or_skip():
    try:
        from keepaway_lite.keepaway.config import KeepawayConfig
        from keepaway_lite.keepaway.env import KeepawayEnv
        from keepaway_lite.keepaway.policies import make_policy
    except ImportError as exc:
        pytest.skip(f"simulator not available: {exc}")
    return KeepawayConfig, KeepawayEnv, make_policy


def _record(seed: int):
    KeepawayConfig, KeepawayEnv, make_policy = _env_or_skip()
    config = KeepawayConfig.for_task("3v2", field=25)
    env = KeepawayEnv(config, seed=seed)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    agents = [make_policy("random", config.n_keepers, rng) for _ in range(config.n_keepers)]
    return env, animation.record_episode(env, agents, max_cycles=3000)


def test_record_episode_on_the_simulator_ends_with_the_episode_end():
    _env, frames = _record(seed=3)
    last = frames[-1]
    assert len(frames) == last.cycle + 1
    half_l, half_w = last.field_length / 2, last.field_width / 2
    out = abs(last.ball[0]) >= half_l or abs(last.ball[1]) >= half_w
    # the episode ended: the ball is out, or a taker is within kickable distance
    d_taker = np.hypot(*(np.asarray(last.takers) - np.asarray(last.ball)).T).min()
    assert out or d_taker <= draw.KICKABLE_RADIUS + 1e-6
    assert all(f.episode == frames[0].episode for f in frames)
    ax = draw.draw_frame(last)
    assert len(visible(ax, "keeper")) == 3 and len(visible(ax, "taker")) == 2


def test_record_episode_same_seed_same_frames():
    _, a = _record(seed=11)
    _, b = _record(seed=11)
    assert len(a) == len(b)
    for fa, fb in zip(a, b):
        np.testing.assert_array_equal(fa.keepers, fb.keepers)
        np.testing.assert_array_equal(fa.takers, fb.takers)
        np.testing.assert_array_equal(fa.ball, fb.ball)
        assert (fa.holder, fa.pass_target, fa.cycle) == (fb.holder, fb.pass_target, fb.cycle)


def test_segments_finds_runs_of_hold_pass_and_loose():
    kinds = ["loose", "loose", "hold", "hold", "pass", "pass", "pass", "hold", "loose"]
    frames = [make_frame(holder=0 if k == "hold" else None, pass_target=1 if k == "pass" else None)
              for k in kinds]
    assert animation.segments(frames, "hold") == [(2, 4), (7, 8)]
    assert animation.segments(frames, "pass") == [(4, 7)]
    assert animation.segments(frames, "loose") == [(0, 2), (8, 9)]
    with pytest.raises(ValueError, match="what must be one of"):
        animation.segments(frames, "kick")


def test_record_episode_runs_setup_after_begin_episode():
    env = FakeEnv()
    seen = []
    frames = animation.record_episode(env, None, setup=lambda e: seen.append(e.cycle), max_cycles=2)
    assert seen == [0] and len(frames) == 3


def test_segments_split_when_the_pass_target_or_the_holder_changes():
    frames = [make_frame(holder=None, pass_target=1), make_frame(holder=None, pass_target=1),
              make_frame(holder=None, pass_target=2), make_frame(holder=0),
              make_frame(holder=1), make_frame(holder=1)]
    assert animation.segments(frames, "pass") == [(0, 2), (2, 3)]
    assert animation.segments(frames, "hold") == [(3, 4), (4, 6)]


def test_label_corners_keep_close_labels_apart():
    assert draw.label_corners(np.array([[0.0, 0.0], [10.0, 0.0]]), 1.0) == [0, 0]
    corners = draw.label_corners(np.array([[0.0, 0.0], [0.2, 0.0], [0.1, 0.1]]), 1.0)
    assert corners[0] == 0 and len(set(corners)) == 3


@pytest.mark.parametrize("n,m", [(3, 2), (5, 4)])
def test_state_order_is_the_order_of_the_state_variables(n, m):
    from keepaway_lite.keepaway.features import state_from_lists

    f = make_frame(n, m, holder=1)
    px = f.keepers[:, 0].tolist() + f.takers[:, 0].tolist()
    py = f.keepers[:, 1].tolist() + f.takers[:, 1].tolist()
    _, order = state_from_lists(px, py, n, m, 1)
    assert draw.state_order(f)[0].tolist() == order  # action k passes to order[k]


def test_episode_ending_only_for_the_recorded_episode():
    class Log:
        episode, cycles, ended_by = 0, 5, "out"

    class Env:
        last_log = Log()

    frames = [make_frame(cycle=k) for k in range(6)]
    assert animation.episode_ending(Env(), frames) == "out"
    assert animation.episode_ending(Env(), frames[:4]) is None  # cut short
    assert animation.episode_ending(object(), frames) is None
    anim = animation.animate(frames, ending="out", dpi=30)
    animation.to_jshtml(anim)  # draws every frame, the last one last
    assert anim._fig.axes[0].get_title().endswith("cycle 5 (0.5 s) | K1 holds the ball | ended: out")


def test_episode_ending_on_the_simulator():
    env, frames = _record(seed=5)
    assert animation.episode_ending(env, frames) in ("turnover", "out")


def test_getopen_grid_marks_the_points_a_taker_blocks():
    from keepaway_lite.keepaway.config import KeepawayConfig

    config = KeepawayConfig.for_task("3v2", field=25)
    pts = draw.getopen_points(config)
    assert pts.shape == (25, 2)
    assert pts.min() == pytest.approx(-12.5 * 0.7) and pts.max() == pytest.approx(12.5 * 0.7)
    keepers = np.array([[-8.0, -8.0], [8.0, -8.0], [8.0, 8.0]])
    # takers behind the ball: every lane is open
    far = StandInFrame(keepers, np.array([[-12.0, -12.0], [-12.0, -11.0]]), np.array([-7.5, -8.0]),
                       np.zeros(2), np.zeros(3), np.zeros(2), holder=0, pass_target=None)
    ax = draw.draw_getopen_grid(far, config)
    offsets = {c.get_gid(): len(c.get_offsets()) for c in ax.collections}
    assert offsets == {"getopen-open": 25, "getopen-blocked": 0}
    # a taker on the diagonal from the ball blocks the points behind it
    near = StandInFrame(keepers, np.array([[-4.0, -4.5], [-12.0, -11.0]]), np.array([-7.5, -8.0]),
                        np.zeros(2), np.zeros(3), np.zeros(2), holder=0, pass_target=None)
    ax = draw.draw_getopen_grid(near, config, cones=True)
    offsets = {c.get_gid(): len(c.get_offsets()) for c in ax.collections}
    assert offsets["getopen-blocked"] > 0 and sum(offsets.values()) == 25
    assert len(visible(ax, "getopen-cone")) == offsets["getopen-blocked"]


def test_picture_command_writes_a_png(tmp_path, capsys):
    from keepaway_lite.cli import main

    out = tmp_path / "ep.png"
    assert main(["picture", "--task", "3v2", "--seed", "1", "--cycles", "20", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000
    assert main(["picture", "--cycles", "0", "--out", str(out)]) == 2  # bad input: a clear error, no traceback
    assert "cycles must be" in capsys.readouterr().err


# --------------------------------------------------------------------------- text that reads on a projector
def _texts(fig):
    from matplotlib.text import Text

    fig.canvas.draw()
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]


def test_field_has_metre_axis_labels_and_text_of_9_points_or_more():
    ax = draw.draw_frame(make_frame(), legend=True, title="a title")
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    texts = _texts(ax.figure)
    assert min(t.get_fontsize() for t in texts) >= draw.MIN_FONT == 9
    # the legend sits under the axis label, not on it
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend().get_window_extent(renderer)
    assert legend.y1 <= ax.xaxis.label.get_window_extent(renderer).y0
    hidden = draw.draw_frame(make_frame(), axes=False)
    assert hidden.get_xlabel() == "" and not hidden.axison


def test_animation_and_widget_frames_keep_the_axis_labels_inside_the_picture():
    import io

    from PIL import Image

    anim = animation.animate([make_frame(cycle=k) for k in range(2)], close=False)  # closed by the fixture
    fig = anim._fig
    assert fig.dpi == animation.ANIMATION_DPI == 72  # as the shipped still figures
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    for label in (ax.xaxis.label, ax.yaxis.label, ax.title):
        box = label.get_window_extent(renderer)
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1
    with Image.open(io.BytesIO(animation.frame_png(make_frame()))) as im:
        assert im.size == (500, 500)  # shown 1:1 by the widget's 500 px image
