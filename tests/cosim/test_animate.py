"""The animation of a recorded throw (cosim.animate, `cosim animate`, `cosim throw --animate`), on
co-simulated throws: one frame per sample or per stride, the hit marker where the plant found the
crossing of the plane, a trace without a release or without a hit animates with its message, and
every bad input is refused before any work, naming the option, the value and what is allowed."""
from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import cosim
from cosim import animate
from cosim.cli import main
from cosim.trace import read_trace, ThrowResult
from cosim.scenario import load_scenario
from cosim.trace_flight import Geometry, NO_PLANE, NO_RELEASE, flight_of, settings_beside

DRAG = {"plant": {"air_drag": True, "drag_coefficient": 10.0, "object_diameter_m": 0.1}}


@pytest.fixture(scope="module")
def paper():
    return load_scenario()


@pytest.fixture(scope="module")
def geom(paper):
    return Geometry.of(paper)


@pytest.fixture(scope="module")
def throw(fmu_file):
    """An undisturbed throw of the proposed controller (a hit)."""
    return cosim.simulate_throw(fmu=fmu_file)


@pytest.fixture(scope="module")
def traced(throw, tmp_path_factory):
    """The throw's trace on disk with its settings beside it, as `cosim throw --trace` leaves it."""
    from cosim.files import write_text
    path = tmp_path_factory.mktemp("trace") / "throw.csv"
    throw.write_csv(path)
    write_text(settings_beside(path), load_scenario().to_toml())
    return path


def _expected_frames(n_samples: int, stride: int, end_after_trace: bool) -> int:
    """Samples 0, stride, 2 stride, ..., the last sample, and the hit after the trace's end."""
    at_stride = (n_samples - 1) // stride + 1
    return at_stride + (1 if (n_samples - 1) % stride else 0) + (1 if end_after_trace else 0)


def _truncated(throw, n: int) -> ThrowResult:
    return ThrowResult(throw.columns, throw.units, throw.data[:n].copy(), math.nan, math.nan, math.nan)


# --- frames ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("stride", [1, 2, 7, 50])
def test_one_frame_per_sample_or_per_stride_then_the_hit(throw, geom, stride):
    n = len(throw.data)
    flight = flight_of(throw, geom)
    frames = animate.frames_of(throw, flight, stride)
    assert len(frames) == _expected_frames(n, stride, True)
    t = throw.column("time")
    sample_frames = [f for f in frames if f.phase == "trace"]
    assert [f.row for f in sample_frames[:len(range(0, n, stride))]] == list(range(0, n, stride))
    assert sample_frames[-1].row == n - 1 and [f.t for f in sample_frames] == [t[f.row] for f in sample_frames]
    # the master stops in the sample that crosses the plane: the hit is the one frame after the trace
    assert [f.phase for f in frames[len(sample_frames):]] == ["end"]
    assert t[-1] < frames[-1].t < t[-1] + geom.Ts


def test_the_gif_has_the_frames_of_its_stride_at_the_stated_size(throw, geom, tmp_path):
    out = tmp_path / "throw.gif"
    anim = animate.animate(throw, geom, out, stride=20, dpi=40)
    assert anim.frames == _expected_frames(len(throw.data), 20, True)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == anim.frames
        assert im.size == (400, 184)        # the figure's 10 x 4.6 inches at 40 dpi
    assert not list(tmp_path.glob(".*tmp*")), "written atomically"


# --- the hit point -----------------------------------------------------------------------------------
def test_the_hit_marker_is_where_the_plant_found_the_object_crossing_the_plane(throw, geom, traced):
    back = read_trace(traced)            # the same numbers read back from the CSV
    for trace in (throw, back):
        scene = animate.Scene(trace, geom, stride=10)
        try:
            scene.draw(0)
            assert not scene.hit_marker.get_visible()
            scene.draw(len(scene) - 1)
            assert scene.hit_marker.get_visible()
            (x,), (y,) = scene.hit_marker.get_data()
        finally:
            scene.close()
        # the plant's crossing of x = x_e (its target error e = y_e - y_hit, its t_hit)
        assert x == pytest.approx(geom.x_e, abs=1e-12)
        assert y == pytest.approx(throw.flight["y_hit"], abs=1e-12)
        assert geom.y_e - y == pytest.approx(throw.target_error, abs=1e-12)
        assert scene.flight.end[0] == pytest.approx(throw.flight["t_hit"], abs=1e-12)
    # the trace ends before the plane; the last sample's object is short of it by under a sample
    x_last, xdot = throw.column("object_x")[-1], throw.column("object_xdot")[-1]
    assert 0 < (x_last - geom.x_e) < abs(xdot) * geom.Ts


def test_a_trace_cut_in_the_air_is_carried_on_to_the_plants_hit(throw, geom):
    """Cut three samples after the release (as t_max would), the flight is carried on ballistically
    at the sample period, one frame per sample, to the hit the plant found (exact: a parabola)."""
    k = int(np.argmax(throw.column("released") > 0.5))
    cut = _truncated(throw, k + 3)
    fl = flight_of(cut, geom)
    assert fl.outcome == "hit" and fl.end_carried
    assert fl.hit[2] == pytest.approx(throw.flight["y_hit"], abs=1e-12)
    frames = animate.frames_of(cut, fl, 1)
    n_after = len(throw.data) - (k + 3)        # the samples the master recorded after the cut
    assert [f.phase for f in frames].count("carried") == n_after
    assert len(frames) == k + 3 + n_after + 1
    # the carried samples are where the trace has them
    carried = fl.carried
    assert np.allclose(carried[:, 1], throw.column("object_x")[k + 3:], atol=1e-12)
    assert np.allclose(carried[:, 2], throw.column("object_y")[k + 3:], atol=1e-12)


def test_the_hand_opens_at_the_recorded_release_instant(throw, geom):
    flight = flight_of(throw, geom)
    assert flight.release_instant == pytest.approx(throw.flight["release_time"], abs=1e-15)
    t = throw.column("time")
    k = flight.release_row
    assert t[k - 1] < flight.release_instant <= t[k]
    scene = animate.Scene(throw, geom, stride=1)
    try:
        scene.draw(k - 1)
        closed = np.array(scene.fingers.get_data(), dtype=float)
        scene.draw(k)
        opened = np.array(scene.fingers.get_data(), dtype=float)
        assert f"released at {flight.release_instant:.4f} s" in scene.arm_text.get_text()
    finally:
        scene.close()
    gap = lambda f: math.hypot(f[0, 1] - f[0, 4], f[1, 1] - f[1, 4])   # the finger tips' distance
    assert gap(opened) > 2 * gap(closed)


# --- traces without a release or a hit -------------------------------------------------------------
def _last_frame_says(trace, geom, stride: int, text: str) -> None:
    """The last frame of the trace's animation shows the message `text` and no hit marker."""
    scene = animate.Scene(trace, geom, stride=stride)
    try:
        scene.draw(len(scene) - 1)
        assert scene.message.get_visible() and text in scene.message.get_text()
        assert not scene.hit_marker.get_visible()
    finally:
        scene.close()


def test_a_trace_that_never_released_animates_with_the_message(throw, geom, tmp_path):
    k = int(np.argmax(throw.column("released") > 0.5))
    short = _truncated(throw, k - 5)          # cut before the release
    out = tmp_path / "held.gif"
    with pytest.warns(animate.AnimationWarning, match=NO_RELEASE):
        anim = animate.animate(short, geom, out, stride=10, dpi=30)
    assert anim.flight.outcome == "held" and math.isnan(anim.target_error)
    assert anim.frames == _expected_frames(k - 5, 10, False)
    with Image.open(out) as im:
        assert im.n_frames == anim.frames
    _last_frame_says(short, geom, 10, NO_RELEASE)


def test_a_real_throw_stopped_before_its_release_says_so(fmu_file, geom, tmp_path):
    short = cosim.simulate_throw(fmu=fmu_file, t_max=0.1)     # the master stops at 0.1 s
    assert not (short.column("released") > 0.5).any()
    with pytest.warns(animate.AnimationWarning, match=NO_RELEASE):
        anim = animate.animate(short, geom, tmp_path / "short.gif", stride=5, dpi=30)
    assert anim.flight.message.startswith(NO_RELEASE)


def test_a_throw_that_never_reaches_the_plane_animates_with_the_message(fmu_file, tmp_path):
    """A light, large object in dense drag stalls and falls to the floor before the plane."""
    throw = cosim.simulate_throw(DRAG, fmu=fmu_file)
    assert throw.flight["status"] == "landed"
    geom = Geometry.of(load_scenario(overrides=DRAG))
    with pytest.warns(animate.AnimationWarning, match="object did not reach x = x_e"):
        anim = animate.animate(throw, geom, tmp_path / "landed.gif", stride=40, dpi=30)
    fl = anim.flight
    assert fl.outcome == "landed" and fl.hit is None and math.isnan(anim.target_error)
    # where the plant says it landed (the flight after the trace's last sample is carried on with
    # the plant's drag law at the sample period: equal to 1e-6 m)
    assert fl.end[2] == pytest.approx(geom.floor_y, abs=1e-12)
    assert fl.end[1] == pytest.approx(throw.flight["end_x"], abs=1e-6)
    _last_frame_says(throw, geom, 40, NO_PLANE)


def test_with_air_drag_the_hit_is_still_the_plants(fmu_file):
    config = {"plant": {"air_drag": True}}
    throw = cosim.simulate_throw(config, fmu=fmu_file)
    geom = Geometry.of(load_scenario(overrides=config))
    fl = flight_of(throw, geom)
    assert fl.outcome == "hit" and fl.hit[2] == pytest.approx(throw.flight["y_hit"], abs=1e-9)


# --- the command line --------------------------------------------------------------------------------
def test_cosim_animate_finds_the_settings_beside_the_trace(traced, capsys):
    out = traced.with_name("a.gif")
    assert main(["animate", str(traced), "--out", str(out), "--stride", "30", "--dpi", "30"]) == 0
    assert "frames" in capsys.readouterr().out and out.stat().st_size > 0


def test_cosim_animate_warns_on_stderr_for_a_throw_without_a_hit(fmu_file, tmp_path, capsys):
    throw = cosim.simulate_throw(DRAG, fmu=fmu_file)
    trace = tmp_path / "landed.csv"
    throw.write_csv(trace)
    settings = tmp_path / "drag.toml"
    settings.write_text("[plant]\nair_drag = true\ndrag_coefficient = 10.0\nobject_diameter_m = 0.1\n")
    assert main(["animate", str(trace), "--config", str(settings), "--stride", "50", "--dpi", "30"]) == 0
    err = capsys.readouterr().err
    assert "cosim animate: warning:" in err and "object did not reach x = x_e" in err
    assert trace.with_suffix(".gif").is_file()


def test_cosim_animate_without_settings_or_with_other_settings_is_a_clear_error(throw, tmp_path, capsys):
    lone = tmp_path / "lone.csv"
    throw.write_csv(lone)
    assert main(["animate", str(lone)]) == 2
    err = capsys.readouterr().err
    assert "--config" in err and "settings.toml" in err and "Traceback" not in err
    other = tmp_path / "longer.toml"
    other.write_text("[scenario]\nlink2_length_m = 0.35\n")
    assert main(["animate", str(lone), "--config", str(other)]) == 2
    err = capsys.readouterr().err
    assert "link lengths" in err and "l2 = 0.35 m" in err
    assert not list(tmp_path.glob("*.gif"))


@pytest.mark.parametrize("args, words", [
    (["--animate", "{tmp}/t.avi"], ["--animate", "t.avi", "'.avi'", ".gif", ".mp4"]),
    (["--animate", "{tmp}/t"], ["--animate", "unknown suffix", ".gif"]),
    (["--animate", "{tmp}/no/t.gif"], ["--animate", "does not exist"]),
    (["--animate", "{tmp}", ], ["--animate", "is a folder"]),
    (["--animate", "{tmp}/t.gif", "--stride", "0"], ["--stride = 0", "[1, 1000]"]),
    (["--animate", "{tmp}/t.gif", "--stride", "1001"], ["--stride = 1001", "[1, 1000]"]),
    (["--animate", "{tmp}/t.gif", "--dpi", "5"], ["--dpi = 5", "[20, 300]"]),
    (["--animate", "{tmp}/t.gif", "--fps", "100"], ["--fps = 100", "[1, 50]"]),
    (["--animate", "{tmp}/t.gif", "--belt-exaggeration", "0.5"], ["--belt-exaggeration = 0.5", "[1, 200]"]),
])
def test_cosim_throw_refuses_a_bad_animation_before_the_throw(tmp_path, capsys, monkeypatch, args, words):
    def no_throw(*a, **k):
        raise AssertionError("the throw ran")
    monkeypatch.setattr(cosim.api, "simulate_throw", no_throw)
    code = main(["throw", *[a.format(tmp=tmp_path) for a in args]])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_an_mp4_without_ffmpeg_is_refused_naming_what_is_allowed(tmp_path, capsys, monkeypatch):
    from matplotlib import animation as mpl_animation
    monkeypatch.setattr(mpl_animation.writers, "is_available", lambda name: name == "pillow")
    monkeypatch.setattr(cosim.api, "simulate_throw", lambda *a, **k: pytest.fail("the throw ran"))
    assert main(["throw", "--animate", str(tmp_path / "t.mp4")]) == 2
    err = capsys.readouterr().err
    assert "--animate" in err and "t.mp4" in err and "ffmpeg" in err and ".gif" in err


def _has_ffmpeg() -> bool:
    from matplotlib import animation as mpl_animation
    return mpl_animation.writers.is_available("ffmpeg")


@pytest.mark.skipif(not _has_ffmpeg(), reason="ffmpeg not installed (apt-get install ffmpeg): .mp4 is refused then")
def test_an_mp4_where_ffmpeg_is_installed_has_the_frames_of_its_stride(throw, geom, tmp_path):
    import shutil
    import subprocess
    out = tmp_path / "throw.mp4"
    anim = animate.animate(throw, geom, out, stride=30, dpi=45)     # 450 x 207: ffmpeg rounds to even pixels
    assert out.read_bytes()[4:8] == b"ftyp"
    if shutil.which("ffprobe"):
        probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                                "stream=nb_read_frames", "-of", "csv=p=0", str(out)], capture_output=True, text=True)
        assert int(probe.stdout.strip()) == anim.frames == _expected_frames(len(throw.data), 30, True)


def test_too_many_frames_are_refused_with_the_stride_that_would_do(throw, geom, tmp_path, monkeypatch):
    monkeypatch.setattr(animate, "MAX_FRAMES", 50)
    with pytest.raises(ValueError) as info:
        animate.animate(throw, geom, tmp_path / "t.gif", stride=1)
    text = str(info.value)
    n = _expected_frames(len(throw.data), 1, True)
    assert f"--stride 1 gives {n} frames; at most 50" in text and "use --stride 4 or more" in text
    assert not list(tmp_path.iterdir())


def test_cosim_throw_animates_the_throw_it_ran_and_keeps_the_trace(tmp_path, capsys):
    trace, gif = tmp_path / "t.csv", tmp_path / "t.gif"
    assert main(["throw", "--trace", str(trace), "--animate", str(gif), "--stride", "40", "--dpi", "30"]) == 0
    out = capsys.readouterr().out
    assert "animation:" in out and gif.is_file() and trace.is_file()
    assert settings_beside(trace).is_file()
    with Image.open(gif) as im:
        assert im.n_frames == _expected_frames(len(read_trace(trace).data), 40, True)
