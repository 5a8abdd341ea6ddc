"""Keepaway in time: record an episode's frames, animate them, save or watch them.

Built on the still pictures of :mod:`keepaway_lite.keepaway.draw` (its :class:`FramePlot` is kept
and moved frame by frame), and like them reading only
:class:`~keepaway_lite.keepaway.env.Frame` snapshots.

- :func:`record_episode` plays one episode through ``env.begin_episode`` /
  ``env.step_cycle`` / ``env.frame`` (the code path of ``env.run_episode``) and
  returns its frames; :func:`episode_ending` says how it ended and :func:`segments`
  finds the runs of holding, passing and loose-ball frames in it.
- :func:`animate`, :func:`to_jshtml` and :func:`save_gif` make moving pictures
  (jshtml for notebooks, GIF through Pillow; no ffmpeg needed); :func:`frame_png`
  draws one frame to PNG bytes, the images the widget plays.
- :func:`watch_widget` is an ipywidgets front end: pick a task, a field, a policy
  and a seed, then play the episode or scrub through it (ipywidgets is imported
  only there).
"""
from __future__ import annotations

import base64
import io
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from keepaway_lite._validate import check_choice, check_int
from keepaway_lite.keepaway.draw import (
    CYCLE_SECONDS,
    FramePlot,
    Labels,
    draw_frame,
    frame_caption,
)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.animation import FuncAnimation

#: Room round the field in an animation frame or a widget image (figure fractions): enough for the
#: metre ticks, the "x (m)" / "y (m)" labels and the caption at their font sizes.
FRAME_MARGINS = {"left": 0.15, "right": 0.97, "bottom": 0.13, "top": 0.93}
#: Resolution of animation frames (dots per inch): 72, the resolution the notebooks' still figures
#: ship at, so an animation's 9 pt text shows as large as theirs; each frame is embedded as a PNG.
ANIMATION_DPI = 72
#: Resolution of the widget's images (dots per inch): a 5 in frame is 500 pixels, shown 1:1.
WIDGET_DPI = 100
#: Colours of an embedded animation frame (:func:`to_jshtml`): each frame is stored as a PNG of an
#: adaptive palette this size, about a third of the bytes of matplotlib's RGBA frames and, for these
#: flat drawings, not to be told from them.
JSHTML_COLORS = 64
#: The player's button icons in matplotlib's template (Font Awesome classes, from a CDN) and the
#: characters that replace them, so the player needs no network (U+FE0E: drawn as text, not emoji).
PLAYER_GLYPHS = {
    "fa fa-minus": "\u2212",
    "fa fa-fast-backward": "|\u25c0\ufe0e\u25c0\ufe0e",
    "fa fa-step-backward": "|\u25c0\ufe0e",
    "fa fa-play fa-flip-horizontal": "\u25c0\ufe0e",
    "fa fa-pause": "\u275a\u275a",
    "fa fa-play": "\u25b6\ufe0e",
    "fa fa-step-forward": "\u25b6\ufe0e|",
    "fa fa-fast-forward": "\u25b6\ufe0e\u25b6\ufe0e|",
    "fa fa-plus": "+",
}


# --------------------------------------------------------------------------- recording
def record_episode(
    env: Any,
    agents: Any,
    *,
    max_cycles: int | None = None,
    every: int = 1,
    setup: Callable[[Any], Any] | None = None,
) -> list[Any]:
    """Play one episode on ``env`` with ``agents`` and return its frames.

    The frames are ``env.frame()`` after ``env.begin_episode(agents)`` and after
    each ``env.step_cycle()``: the same code path as ``env.run_episode``, so a
    recorded episode is the episode the environment would have run. The last
    frame is the one in which the episode ended (ball out or taken), unless
    ``max_cycles`` (cycles, >= 1) cut the recording first; the episode is then left
    unfinished on ``env``. ``every`` keeps one frame in ``every`` (the first and
    the last are always kept). ``setup(env)``, when given, runs right after
    ``begin_episode``: e.g. ``lambda e: e.place(players, ball)`` stages a
    situation. Seed the episode with ``env.reset(seed=...)`` before calling.
    """
    check_int("every", every, 1)
    if max_cycles is not None:
        check_int("max_cycles", max_cycles, 1)
    env.begin_episode(agents)
    if setup is not None:
        setup(env)
    frames = [env.frame()]
    cycles = 0
    while True:
        done = env.step_cycle()
        cycles += 1
        last = done or (max_cycles is not None and cycles >= max_cycles)
        if last or cycles % every == 0:
            frames.append(env.frame())
        if last:
            return frames


def episode_ending(env: Any, frames: Sequence[Any]) -> str | None:
    """How the recorded episode ended (``"turnover"`` or ``"out"``), or None if it was cut short.

    Reads ``env.last_log`` and checks that it is the log of the episode of
    ``frames`` (same episode number and length).
    """
    log = getattr(env, "last_log", None)
    if log is None or not frames:
        return None
    last = frames[-1]
    if log.episode != last.episode or log.cycles != last.cycle:
        return None
    return str(log.ended_by)


def segments(frames: Sequence[Any], what: Literal["hold", "pass", "loose"]) -> list[tuple[int, int]]:
    """Runs of consecutive frames in which a keeper holds the ball, a pass is in flight, or neither.

    Returns ``(start, stop)`` index pairs (``frames[start:stop]``), in order. A
    run of ``"pass"`` frames is split where the target changes (a one-touch pass
    on to the next keeper), and a ``"hold"`` run where the holder changes.
    Useful to pick a behaviour out of a recorded episode: the first pass, the
    intercept at the start, a long hold.
    """
    check_choice("what", what, ("hold", "pass", "loose"))

    def state(f: Any) -> tuple[str, int | None]:
        if f.pass_target is not None:
            return "pass", f.pass_target
        return ("hold", f.holder) if f.holder is not None else ("loose", None)

    out: list[tuple[int, int]] = []
    start, current = None, None
    for k, f in enumerate(frames):
        kind, who = state(f)
        if start is not None and (kind, who) != current:
            out.append((start, k))
            start = None
        if kind == what and start is None:
            start, current = k, (kind, who)
    if start is not None:
        out.append((start, len(frames)))
    return out


# --------------------------------------------------------------------------- animation
def animate(
    frames: Sequence[Any],
    interval: int = 100,
    *,
    figsize: tuple[float, float] = (5.0, 5.0),
    dpi: int = ANIMATION_DPI,
    captions: Sequence[str] | None = None,
    ending: str | None = None,
    close: bool = True,
    **draw_kwargs: Any,
) -> FuncAnimation:
    """An animation of ``frames``, one frame per ``interval`` milliseconds (100 = real time).

    The first frame is drawn as :func:`draw_frame` would (``draw_kwargs`` go
    there: labels, kickable, title, axes, ...) and the artists are moved for each
    later frame; ``captions`` (one string per frame) replaces the default titles;
    ``ending`` (e.g. :func:`episode_ending`) is added to the last frame's caption. The
    pyplot figure is closed when ``close`` so a notebook shows only what
    :func:`to_jshtml` returns; saving still works.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    if not frames:
        raise ValueError("frames must hold at least 1 frame, got 0")
    check_int("interval", interval, 1)
    if captions is not None and len(captions) != len(frames):
        raise ValueError(f"captions must have one entry per frame ({len(frames)}), got {len(captions)}")
    if ending is not None:
        labels = draw_kwargs.get("labels", "state")
        captions = list(captions) if captions is not None else [
            frame_caption(f, labels) for f in frames]
        captions[-1] = f"{captions[-1]} | ended: {ending}"
    fig, ax = plt.subplots(figsize=figsize, dpi=dpi)
    fig.subplots_adjust(**FRAME_MARGINS)
    plot = FramePlot(ax, frames[0], **draw_kwargs)

    def update(k: int) -> list:
        plot.update(frames[k], title=None if captions is None else captions[k])
        return plot.artists()

    anim = FuncAnimation(fig, update, frames=len(frames), interval=interval, blit=False,
                         repeat=False)
    if close:
        plt.close(fig)
    return anim


def to_jshtml(anim: FuncAnimation, *, default_mode: str = "once", embed_limit_mb: float = 50.0,
              colors: int | None = JSHTML_COLORS) -> Any:
    """The animation as an HTML player for a notebook (``IPython.display.HTML``; a str without IPython).

    Uses matplotlib's ``to_jshtml`` (frames embedded as PNG; no ffmpeg needed), made to work offline:
    the player's icons are characters (:data:`PLAYER_GLYPHS`) instead of Font Awesome's stylesheet from
    a CDN, so the page fetches nothing. Each frame is stored with an adaptive palette of ``colors``
    colours (2 to 256; :data:`JSHTML_COLORS`), ``None`` keeps matplotlib's RGBA frames.
    ``embed_limit_mb`` raises matplotlib's 20 MB cap on the embedded frames.
    """
    import matplotlib as mpl

    check_choice("default_mode", default_mode, ("once", "loop", "reflect"))
    if colors is not None:
        check_int("colors", colors, 2, 256)
    with mpl.rc_context({"animation.embed_limit": embed_limit_mb}):
        html = anim.to_jshtml(default_mode=default_mode)
    html = offline_player(html)
    if colors is not None:
        html = _FRAME_PNG.sub(lambda m: "data:image/png;base64," + _palette_png(m.group(1), colors), html)
    try:
        from IPython.display import HTML
    except ImportError:  # pragma: no cover
        return html
    return HTML(html)


#: A frame in matplotlib's player: base64 PNG in a JavaScript string, its lines ended by "\\" + newline.
_FRAME_PNG = re.compile(r"data:image/png;base64,((?:[A-Za-z0-9+/=]|\\\n)+)")
_ICON = re.compile(r'<i class="(fa [^"]+)"></i>')
_CDN_LINK = re.compile(r'<link rel="stylesheet"\s+href="https://[^"]*font-awesome[^"]*">\s*')


def offline_player(html: str) -> str:
    """matplotlib's jshtml player ``html`` without its one network resource: the Font Awesome
    stylesheet link dropped and each icon replaced by its :data:`PLAYER_GLYPHS` characters. An icon
    a later matplotlib adds shows as its name (``fa fa-rocket`` as "rocket"), never as an empty
    button; the tests fail on it, so the table gets its glyph."""

    def glyph(m: re.Match) -> str:
        return PLAYER_GLYPHS.get(m.group(1), (m.group(1).split()[1:] or ["?"])[0].removeprefix("fa-"))

    return _ICON.sub(glyph, _CDN_LINK.sub("", html))


def _palette_png(b64: str, colors: int) -> str:
    """One embedded frame (base64 with the player's line ends) as the base64 of a PNG of an adaptive
    ``colors``-colour palette (median cut, no dithering: the same frame gives the same bytes)."""
    from PIL import Image

    with Image.open(io.BytesIO(base64.b64decode(b64.replace("\\\n", "")))) as im:
        # method 0 median cut, dither 0 none (Image.Quantize / Image.Dither, not in Pillow 8)
        small = im.convert("RGB").quantize(colors=colors, method=0, dither=0)
    out = io.BytesIO()
    small.save(out, format="PNG", optimize=True)
    return base64.b64encode(out.getvalue()).decode("ascii")


def save_gif(
    anim_or_frames: FuncAnimation | Sequence[Any],
    path: str | Path,
    fps: int = 10,
    **animate_kwargs: Any,
) -> Path:
    """Save an animation (or a list of frames, animated first) as a GIF via Pillow; return the path.

    ``fps`` frames per second: 10 is real time for one frame per cycle.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    check_int("fps", fps, 1)
    anim = anim_or_frames
    if not isinstance(anim, FuncAnimation):
        anim = animate(list(anim_or_frames), interval=max(1, round(1000 / fps)), **animate_kwargs)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    return path


def frame_png(frame: Any, *, figsize: tuple[float, float] = (5.0, 5.0), dpi: int = WIDGET_DPI,
              **draw_kwargs: Any) -> bytes:
    """One frame drawn with :func:`draw_frame`, as PNG bytes (no pyplot figure left open)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(**FRAME_MARGINS)
    draw_frame(frame, ax, **draw_kwargs)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


# --------------------------------------------------------------------------- widget
def _record_task(task: str, field: float, policy: str, seed: int, max_cycles: int) -> list[Any]:
    """Record one seeded episode of ``task`` on a ``field`` x ``field`` region with ``policy``."""
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.keepaway.policies import make_team

    config = KeepawayConfig.for_task(task, field=field)
    env = KeepawayEnv(config, seed=seed)
    team = make_team(policy, config, np.random.default_rng(seed))
    return record_episode(env, team, max_cycles=max_cycles)


def watch_widget(
    task: str = "3v2",
    field: float = 25.0,
    policy: str = "hand-coded",
    seed: int = 0,
    *,
    max_cycles: int = 600,
    labels: Labels = "state",
    record: Callable[[str, float, str, int, int], list[Any]] | None = None,
) -> Any:
    """An ipywidgets panel to watch one episode: task, field, policy and seed, then play or scrub.

    Press *Run* to record an episode (at most ``max_cycles`` cycles) with the
    chosen settings; the *play* button and the slider move through its frames,
    one per cycle (play runs at real time, 100 ms per cycle). Frames are drawn
    with :func:`draw_frame` into an image, so the panel works with any
    matplotlib backend. ``record(task, field, policy, seed, max_cycles)``
    replaces the recorder (tests use it). Returns the panel (display it, or
    leave it as a cell's last value).
    """
    import ipywidgets as w

    from keepaway_lite.keepaway.policies import POLICY_NAMES, canonical_policy_name

    check_choice("task", task, ("3v2", "4v3", "5v4"))
    check_choice("field", float(field), (20.0, 25.0))
    check_choice("labels", labels, ("state", "physical", "none"))
    check_int("max_cycles", max_cycles, 1)
    policy = canonical_policy_name(policy)
    record = record or _record_task
    task_w = w.Dropdown(options=["3v2", "4v3", "5v4"], value=task, description="task")
    field_w = w.Dropdown(options=[20.0, 25.0], value=float(field), description="field (m)")
    policy_w = w.Dropdown(options=list(POLICY_NAMES), value=policy, description="policy")
    seed_w = w.BoundedIntText(value=seed, min=0, max=2**31 - 1, description="seed")
    labels_w = w.Dropdown(options=["state", "physical", "none"], value=labels, description="labels")
    run_w = w.Button(description="Run", button_style="primary", icon="play")
    play_w = w.Play(value=0, min=0, max=0, step=1, interval=100, description="play")
    slider_w = w.IntSlider(value=0, min=0, max=0, description="cycle", continuous_update=True,
                           layout=w.Layout(width="420px"))
    w.jslink((play_w, "value"), (slider_w, "value"))
    image_w = w.Image(format="png", layout=w.Layout(width="500px"))  # frame_png's 500 pixels, not rescaled
    status_w = w.HTML()
    state: dict[str, Any] = {"frames": [], "cache": {}}

    def show(k: int) -> None:
        frames = state["frames"]
        if not frames:
            return
        key = (k, labels_w.value)
        if key not in state["cache"]:
            state["cache"][key] = frame_png(frames[k], labels=labels_w.value)
        image_w.value = state["cache"][key]

    def run(_: Any = None) -> None:
        status_w.value = "recording ..."
        frames = record(task_w.value, float(field_w.value), policy_w.value, int(seed_w.value),
                        max_cycles)
        state["frames"], state["cache"] = frames, {}
        play_w.value = slider_w.value = 0
        play_w.max = slider_w.max = len(frames) - 1
        secs = frames[-1].cycle * CYCLE_SECONDS
        cut = frames[-1].cycle >= max_cycles
        status_w.value = (f"{len(frames)} frames; " + (f"stopped after {secs:.1f} s (max_cycles)"
                          if cut else f"the episode lasted {secs:.1f} s"))
        show(0)

    slider_w.observe(lambda ch: show(int(ch["new"])), names="value")
    labels_w.observe(lambda ch: show(int(slider_w.value)), names="value")
    run_w.on_click(run)
    run()
    controls = w.VBox([w.HBox([task_w, field_w]), w.HBox([policy_w, seed_w]),
                       w.HBox([labels_w, run_w])])
    return w.VBox([controls, w.HBox([play_w, slider_w]), image_w, status_w])
