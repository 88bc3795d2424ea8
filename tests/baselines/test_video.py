"""Videos of episodes: real-time MP4s with a bounded number of frames, and `fo-envs eval --video`."""

import sys

import gymnasium as gym
import pytest

import fo_envs  # noqa: F401
from baselines.policies import make_policy
from baselines.runner import evaluate, run_episode
from baselines.video import MAX_FPS, StridedRecordVideo, frame_stride, record_episodes, require_moviepy
from fo_envs.cli import main

ENV_ID = "fo_envs/InertialAxis-v0"  # 200 steps at 200 Hz: 1 s


def assert_video(path, frames, fps=25.0):
    """The MP4 at ``path`` decodes to ``frames`` frames (or one fewer: moviepy computes the frame
    count as int(n / fps * fps), which rounds e.g. 11 / 50 * 50 down to 10) written at ``fps``."""
    import imageio_ffmpeg

    assert path.stat().st_size > 1000
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    n = sum(1 for _ in reader)
    assert frames - 1 <= n <= frames, f"{n} frames, expected {frames}"
    assert meta["fps"] == pytest.approx(fps)
    return n


@pytest.mark.parametrize(("render_fps", "stride"), [
    (2000.0, 80),  # the cable robot: 8,000 steps -> 101 frames at 25 fps
    (1000.0, 40),  # the 2R hybrid
    (200.0, 8), (100.0, 4), (25.0, 1), (20.0, 1),
    (30.0, 2),  # 15 fps
    (1.0 / 0.003, 14),  # 333.3 Hz: 23.8 fps, still real time
])
def test_frame_stride_keeps_real_time_at_most_max_fps(render_fps, stride):
    assert frame_stride(render_fps) == stride
    assert render_fps / stride <= MAX_FPS  # at most 25 fps ...
    if stride > 1:
        assert render_fps / (stride - 1) > MAX_FPS  # ... with as few frames dropped as that allows


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf")])
def test_frame_stride_rejects_a_bad_rate(bad):
    with pytest.raises(ValueError, match="render_fps must be finite and > 0"):
        frame_stride(bad)


def test_missing_moviepy_names_the_video_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "moviepy", None)  # import moviepy now raises ImportError
    with pytest.raises(ImportError, match=r"\.\[video\]"):
        require_moviepy()
    with pytest.raises(SystemExit) as exc:  # before the evaluation runs
        main(["eval", ENV_ID, "--policy", "pdd", "--episodes", "1", "--no-progress", "--video", "unused"])
    assert exc.value.code == 2


def test_recorded_episode_is_real_time_and_the_evaluated_one(tmp_path):
    pytest.importorskip("moviepy", reason="the video extra (moviepy) is not installed")
    env = StridedRecordVideo(gym.make(ENV_ID, render_mode="rgb_array"), str(tmp_path / "v"), name_prefix="ia",
                             episode_trigger=lambda _: True)
    assert env.stride == 8 and env.frames_per_sec == pytest.approx(25.0)
    policy = make_policy("pdd", env)
    ep = run_episode(env, policy, seed=0)
    env.close()
    assert ep["length"] == 200
    # the reset frame and one every 8 steps: 26 frames, at 25 fps they span the episode's 1 s
    assert_video(tmp_path / "v" / "ia-episode-0.mp4", frames=1 + 200 // 8)
    (row,) = evaluate(ENV_ID, "pdd", episodes=1, seed=0, progress=False)
    assert ep["reward"] == row["reward"] and ep["metrics"]["ise"] == row["metrics"]["ise"]  # the same episode


def test_eval_video_option_writes_the_requested_episodes(tmp_path, capsys):
    pytest.importorskip("moviepy", reason="the video extra (moviepy) is not installed")
    videos = tmp_path / "videos"
    argv = ["eval", ENV_ID, "--policy", "pd", "--episodes", "2", "--out", str(tmp_path / "runs"),
            "--no-progress", "--video", str(videos), "--video-episodes", "2",
            "--env-kwarg", "duration=0.2"]
    assert main(argv) == 0
    files = sorted(videos.glob("*.mp4"))
    assert [f.name for f in files] == ["InertialAxis-v0-episode-0.mp4", "InertialAxis-v0-episode-1.mp4"]
    out = capsys.readouterr().out
    for f in files:
        assert_video(f, frames=1 + 40 // 8)  # 40 steps of 5 ms
        assert f"wrote {f}" in out
    with pytest.raises(SystemExit) as exc:
        main([*argv[:-4], "--video-episodes", "0"])
    assert exc.value.code == 2


def test_record_episodes_bounds_a_2khz_episode(tmp_path):
    pytest.importorskip("moviepy", reason="the video extra (moviepy) is not installed")
    (path,) = record_episodes("fo_envs/CableFailureRecovery-v0", "nmpc", tmp_path / "v", seed=0,
                              env_kwargs={"duration": 0.2, "break_time": 0.05})
    assert_video(path, frames=1 + 400 // 80)  # 400 steps at 2 kHz: 6 frames at 25 fps, not 401
