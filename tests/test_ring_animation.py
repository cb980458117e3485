"""The motion shown: the animation's frames draw the simulated state at their times, the GIF has those frames, and
the simulate summary and CSV give linear speed and distance beside rad/s (rom.animation, rom.motion)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from ehdflow.cli.main import main
from ehdflow.config.units import MM
from rom import studies
from rom.animation import animation_frames, figure
from rom.params import load_params

DURATION, FPS = 2.0, 5.0


@pytest.fixture(scope="module")
def robot():
    p = load_params()
    return p, studies._run(p, 4.5e3, 5.0, 0.7, DURATION)


def _drawn(params, frames, k):
    """(θ from the ring centre, θ mod 2π from the spoke, ψ from the slug arc's middle, contact x) of frame k, read
    back from the drawn artists [mm → rad]."""
    fig, update, art = figure(params, frames)
    update(k)
    r1 = params.ring.outer_radius / MM
    (cx, mx), (cy, my) = art["mark"].get_data()
    sx, sy = art["slug"].get_data()
    mid = len(sx) // 2
    ring_x = np.asarray(art["ring"].get_data()[0])
    import matplotlib.pyplot as plt

    plt.close(fig)
    assert np.mean(ring_x[:-1]) == pytest.approx(cx, abs=1e-9)   # the ring is drawn round the spoke's centre
    return (cx / r1, math.atan2(-(mx - cx), -(my - cy)), math.atan2(sx[mid] - cx, -(sy[mid] - cy)),
            art["contact"].get_data()[0][0])


def test_frames_draw_the_simulated_angles_at_their_times(robot):
    params, res = robot
    frames = animation_frames(res, FPS)
    assert len(frames) == int(DURATION * FPS) + 1 and frames.t[-1] == pytest.approx(DURATION)
    assert res.theta[-1] > 0.3   # it rolls, so the angles differ from frame to frame
    for k in (0, 4, len(frames) - 1):
        # a frame time lies on the 200 Hz output grid: the drawn state is the simulated sample there
        i = int(np.argmin(np.abs(res.t - frames.t[k])))
        assert res.t[i] == pytest.approx(frames.t[k], abs=1e-9)
        theta, spoke, psi, contact = _drawn(params, frames, k)
        assert theta == pytest.approx(res.theta[i], abs=1e-9)
        assert (spoke - res.theta[i] + math.pi) % (2 * math.pi) - math.pi == pytest.approx(0.0, abs=1e-9)
        assert psi == pytest.approx(res.psi[i], abs=1e-9)
        assert contact == pytest.approx(params.ring.outer_radius * res.theta[i] / MM, abs=1e-9)
    # between samples: the trajectory interpolated at the frame time
    off = animation_frames(res, 3.3)
    k = 5
    assert off.theta[k] == pytest.approx(np.interp(off.t[k], res.t, res.theta), abs=1e-12)
    assert _drawn(params, off, k)[0] == pytest.approx(off.theta[k], abs=1e-9)


def test_the_frame_count_is_capped():
    class Res:
        t = np.linspace(0.0, 100.0, 20001)
        theta = psi = voltage = np.zeros_like(t)

    frames = animation_frames(Res, fps=10.0, max_frames=50)
    assert len(frames) <= 50 and frames.t[-1] == pytest.approx(100.0, rel=0.05)


def test_simulate_animate_writes_the_gif_and_linear_speed(tmp_path):
    out = tmp_path / "o"
    assert main(["ring", "simulate", "--voltage-kV", "4.5", "--frequency-Hz", "5", "--duty", "0.7",
                 "--duration-s", str(DURATION), "--animate", "--animate-fps", str(FPS), "--quiet",
                 "--out", str(out)]) == 0
    s = json.loads((out / "time_response.json").read_text())["summary"]
    gif = Image.open(out / "time_response.gif")
    assert gif.n_frames == s["animation"]["frames"] == int(DURATION * FPS) + 1
    assert gif.info["duration"] == pytest.approx(1000.0 / FPS, abs=1)   # real-time playback
    r1_mm = 20.0
    assert s["ring_radius_mm"] == r1_mm
    assert s["steady_linear_speed_mm_s"] == pytest.approx(r1_mm * s["steady_angular_velocity_rad_s"], rel=1e-12)
    import csv

    rows = list(csv.DictReader((out / "time_response.csv").open()))
    last = rows[-1]
    assert float(last["ring_centre_position_mm"]) == pytest.approx(r1_mm * float(last["ring_angle_rad"]), rel=1e-6)
    assert float(last["linear_speed_mm_s"]) == pytest.approx(r1_mm * float(last["angular_velocity_rad_s"]),
                                                             rel=1e-6, abs=1e-9)
    assert s["distance_travelled_mm"] > float(last["ring_centre_position_mm"]) > 0   # the CSV stops a sample early
    assert s["cost_of_transport"] is None and s["cost_of_transport_note"].startswith("not available")
    assert s["uncertainty"]["estimated"] is False and "not estimated" in s["uncertainty"]["note"]


@pytest.mark.parametrize("flag, value", [("--animate-fps", "0"), ("--animate-fps", "nan"),
                                         ("--uncertainty-samples", "-1")])
def test_bad_animation_and_sample_options_are_named(tmp_path, capsys, flag, value):
    assert main(["ring", "simulate", "--animate", flag, value, "--duration-s", "0.5", "--out", str(tmp_path)]) == 2
    assert flag in capsys.readouterr().err
    assert not (tmp_path / "time_response.gif").exists()
