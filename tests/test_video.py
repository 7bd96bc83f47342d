"""`tether eval --record` keeps a message log of real test episodes; `tether replay render`
animates one of them (GIF through Pillow, MP4 through ffmpeg) or draws its trajectories (PNG);
`tether eval` keeps its summary in its run directory, by default runs/eval-TIME."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
from conftest import HANG_S, ROOT, tether
from PIL import Image

from sim_server.animate import HOLD_LAST_S, frame_ticks

MAX_TICKS = 60
EPISODES = 2


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A short real evaluation of the scripted controller with every episode logged."""
    where = tmp_path_factory.mktemp("recorded")
    config = where / "tiny.yaml"
    config.write_text(f"world: {{max_ticks: {MAX_TICKS}}}\n")
    result = tether("eval", "--config", str(config), "--policy", "baseline",
                    "--episodes", str(EPISODES), "--run-dir", str(where / "eval"),
                    "--record", str(where / "log"))
    return where, json.loads(result.stdout), result.stderr


def test_eval_record_keeps_a_log_of_every_episode(recorded):
    where, summary, stderr = recorded
    log = where / "log" / "messages.tlog"
    assert summary["log"] == str(log) and log.is_file()
    assert f"message log of {EPISODES} episodes in {log}" in stderr
    info = json.loads(tether("replay", "info", str(log)).stdout)
    assert [e["ticks"] for e in info["episodes"]] == [MAX_TICKS] * EPISODES
    assert all(e["finished"] for e in info["episodes"])
    assert json.loads(tether("replay", "verify", str(log)).stdout)["ok"]


def test_eval_keeps_its_summary_with_provenance_in_its_run_dir(recorded):
    where, summary, _ = recorded
    kept = json.loads((where / "eval" / "eval.json").read_text())
    assert kept == summary
    assert kept["episodes"] == EPISODES and kept["run_dir"] == str(where / "eval")
    assert {"code", "versions", "machine", "config_sha256"} <= set(kept["provenance"])


def test_eval_without_run_dir_keeps_it_under_runs(tmp_path):
    (tmp_path / "tiny.yaml").write_text("world: {max_ticks: 5}\n")
    result = subprocess.run([sys.executable, "-m", "tether", "eval", "--config", "tiny.yaml",
                             "--episodes", "1"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=HANG_S, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert result.returncode == 0, result.stderr
    (run_dir,) = (tmp_path / "runs").glob("eval-*")
    assert json.loads((run_dir / "eval.json").read_text()) == json.loads(result.stdout)


def test_record_episodes_logs_the_same_first_episodes(recorded, tmp_path):
    where, summary, _ = recorded
    result = tether("eval", "--config", str(where / "tiny.yaml"), "--episodes", str(EPISODES),
                    "--run-dir", str(tmp_path / "eval"), "--record", str(tmp_path / "log"),
                    "--record-episodes", "1")
    partial = json.loads(result.stdout)
    assert partial["log_matches_eval"] is True
    first = json.loads(tether("replay", "info", partial["log"]).stdout)["episodes"]
    every = json.loads(tether("replay", "info", summary["log"]).stdout)["episodes"]
    assert len(first) == 1 and first[0]["seed"] == every[0]["seed"]


def test_render_gif_has_one_frame_per_every_ticks(recorded, tmp_path):
    where, _, _ = recorded
    out = tmp_path / "episode.gif"
    tether("replay", "render", str(where / "log" / "messages.tlog"), "--episode", "1",
           "--out", str(out), "--every", "7", "--fps", "10")
    expected = frame_ticks(MAX_TICKS + 1, 7)  # the start pose, then one per tick
    assert list(expected[-2:]) == [56, MAX_TICKS] and len(expected) == 10
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == len(expected)
        assert gif.info["duration"] == 100  # 10 frames per second
        gif.seek(gif.n_frames - 1)
        assert gif.info["duration"] == int(1000 * HOLD_LAST_S)  # the outcome stays readable
    assert not list(tmp_path.glob(".*"))  # written beside, then renamed


def test_render_default_stride_gives_about_150_frames_for_a_full_episode():
    assert len(frame_ticks(4501)) == 151  # 4,500 ticks at 30 a frame, and the start
    assert len(frame_ticks(61)) == 61


def test_render_png_keeps_the_trajectory_figure(recorded, tmp_path):
    where, _, _ = recorded
    out = tmp_path / "episode.png"
    tether("replay", "render", str(where / "log" / "messages.tlog"), "--out", str(out))
    with Image.open(out) as png:
        assert png.format == "PNG" and png.size[0] > 600


def test_render_mp4_without_ffmpeg_says_how_to_get_it(recorded, tmp_path):
    where, _, _ = recorded
    bare = tmp_path / "bin"
    bare.mkdir()
    out = tmp_path / "episode.mp4"
    result = subprocess.run(
        [sys.executable, "-m", "tether", "replay", "render", str(where / "log" / "messages.tlog"),
         "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S,
        env={**os.environ, "PATH": str(bare)})
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "ffmpeg" in result.stderr
    assert "Traceback" not in result.stderr and not out.exists()


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed here")
def test_render_mp4_with_ffmpeg(recorded, tmp_path):
    where, _, _ = recorded
    out = tmp_path / "episode.mp4"
    tether("replay", "render", str(where / "log" / "messages.tlog"), "--out", str(out),
           "--every", "10")
    assert out.read_bytes()[4:8] == b"ftyp"
