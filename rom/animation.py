"""The rolling motion shown: a GIF of the ring, its slug arc and its contact point (matplotlib, PillowWriter).

Frames are taken at ``fps`` frames per simulated second (playback in real time), at most ``max_frames`` (the
rate is lowered to fit). Each frame draws, in mm, with the ring rolling without slip on the floor y = 0:

* the ring (outer radius R1) centred at (R1 θ, R1), and a spoke from the centre to the ring's mark, which sits
  at the absolute angle −θ from the downward vertical;
* the channel centre-line (radius R2) and the slug, the arc ψ ± β of it (ψ = φ − θ the slug's absolute angle,
  β its half-angle, ``rom.slug``);
* the contact point (R1 θ, 0) and a ruler on the floor (ticks every 10 mm), the view following the ring.

``frame_state(frames, k)`` is what frame k draws (θ, ψ interpolated linearly in the sampled trajectory at the
frame's time); ``figure(params, frames)`` returns the figure and its ``update(k)``, so a test can read the drawn
artists back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehdflow.config.units import KV, MM

DEFAULT_FPS = 10.0
MAX_FRAMES = 300
DPI = 72


@dataclass(frozen=True)
class Frames:
    """Frame times [s] and the state each frame draws: ring angle θ [rad], slug angle ψ [rad], voltage [V]."""

    t: np.ndarray
    theta: np.ndarray
    psi: np.ndarray
    voltage: np.ndarray
    fps: float

    def __len__(self) -> int:
        return int(self.t.size)


def animation_frames(res, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES) -> Frames:
    """The frames of SimulationResult ``res``: times k/fps over [0, t_end] (fps lowered so that there are at most
    ``max_frames``), θ and ψ interpolated linearly at them, the drive voltage of the sample at or before."""
    t = np.asarray(res.t, dtype=float)
    span = float(t[-1] - t[0])
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps = {fps!r}: a frame rate > 0")
    fps = min(float(fps), (max_frames - 1) / span) if span > 0 else float(fps)
    times = t[0] + np.arange(int(math.floor(span * fps + 1e-9)) + 1) / fps
    idx = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 1)
    return Frames(times, np.interp(times, t, res.theta), np.interp(times, t, res.psi),
                  np.asarray(res.voltage, dtype=float)[idx], fps)


def frame_state(params, frames: Frames, k: int, half_angle: float) -> dict:
    """What frame ``k`` draws [m]: ``centre``, ``mark`` (end of the spoke), ``contact``, ``slug`` (x, y arrays of
    the arc ψ ± ``half_angle`` on R2)."""
    r1, r2 = params.ring.outer_radius, params.ring.inner_radius
    th, ps = float(frames.theta[k]), float(frames.psi[k])
    cx, cy = r1 * th, r1
    a = np.linspace(ps - half_angle, ps + half_angle, 41)   # odd: the middle point is ψ
    return {"centre": (cx, cy), "mark": (cx - r1 * math.sin(th), cy - r1 * math.cos(th)), "contact": (cx, 0.0),
            "slug": (cx + r2 * np.sin(a), cy - r2 * np.cos(a))}


def figure(params, frames: Frames, title: str = ""):
    """(fig, update, artists): the animation's figure and ``update(k)`` drawing frame k (returns the artists)."""
    from ehdflow.io.figures import new_figure
    from rom.slug import slug_geometry

    beta = slug_geometry(params).half_angle
    r1, r2 = params.ring.outer_radius / MM, params.ring.inner_radius / MM
    fig, ax = new_figure(figsize=(6.4, 3.6))
    fig.set_layout_engine("none")   # a fixed layout: the frames do not move, and each draws once
    ax.set_position([0.03, 0.14, 0.94, 0.76])
    ax.set_aspect("equal")
    lo, hi = r1 * float(np.min(frames.theta)) - 4 * r1, r1 * float(np.max(frames.theta)) + 4 * r1
    ticks = np.arange(10.0 * math.floor(lo / 10), hi + 10.0, 10.0)
    ax.axhline(0.0, color="0.3", lw=1.5)
    ax.vlines(ticks, -0.12 * r1, 0.0, color="0.5", lw=0.8)
    for x in ticks[np.isclose(np.mod(ticks, 50.0), 0.0)]:
        ax.text(x, -0.2 * r1, f"{x:g}", ha="center", va="top", fontsize=7, color="0.4")
    theta = np.linspace(0.0, 2 * math.pi, 120)
    ring, = ax.plot([], [], color="k", lw=2, label="ring")
    channel, = ax.plot([], [], color="0.7", lw=1, ls="--")
    slug, = ax.plot([], [], color="tab:blue", lw=5, solid_capstyle="butt", label="slug")
    spoke, = ax.plot([], [], color="tab:orange", lw=1.5, label="mark")
    contact, = ax.plot([], [], "o", color="tab:red", ms=6, label="contact point")
    text = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", fontsize=8, family="monospace")
    ax.set(xlabel="ruler x [mm]", xticks=[], yticks=[], title=title)
    ax.legend(loc="center right", fontsize=7)
    artists = {"ring": ring, "channel": channel, "slug": slug, "mark": spoke, "contact": contact, "text": text}

    def update(k: int):
        s = frame_state(params, frames, k, beta)
        cx, cy = (c / MM for c in s["centre"])
        ring.set_data(cx + r1 * np.cos(theta), cy + r1 * np.sin(theta))
        channel.set_data(cx + r2 * np.cos(theta), cy + r2 * np.sin(theta))
        slug.set_data(s["slug"][0] / MM, s["slug"][1] / MM)
        spoke.set_data([cx, s["mark"][0] / MM], [cy, s["mark"][1] / MM])
        contact.set_data([s["contact"][0] / MM], [0.0])
        ax.set_xlim(cx - 3.0 * r1, cx + 3.0 * r1)
        ax.set_ylim(-0.6 * r1, 2.4 * r1)
        text.set_text(f"t = {frames.t[k]:6.2f} s   θ = {frames.theta[k]:7.3f} rad   x = {cx:7.1f} mm   "
                      f"{'ON ' if frames.voltage[k] else 'off'} {abs(frames.voltage[k]) / KV:g} kV")
        return list(artists.values())

    return fig, update, artists


def write_animation(path, params, res, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES,
                    title: str = "") -> tuple:
    """Write the GIF of run ``res`` to ``path`` atomically; returns (path, Frames)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    from ehdflow.io.atomic import atomic_path

    frames = animation_frames(res, fps, max_frames)
    fig, update, _ = figure(params, frames, title)
    writer = PillowWriter(fps=frames.fps)
    try:
        with atomic_path(Path(path)) as tmp, writer.saving(fig, str(tmp), DPI):
            for k in range(len(frames)):   # one draw per frame (FuncAnimation.save draws each twice)
                update(k)
                writer.grab_frame()
    finally:
        plt.close(fig)
    return Path(path), frames


def animation_summary(path, frames: Frames) -> dict:
    """The animation's entry of a simulate summary."""
    return {"file": Path(path).name, "frames": len(frames), "frames_per_second": frames.fps,
            "playback": "real time", "first_frame_s": float(frames.t[0]), "last_frame_s": float(frames.t[-1])}
