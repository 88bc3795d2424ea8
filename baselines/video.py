"""Videos of a policy's episodes (``fo-envs eval ... --video DIR``), through Gymnasium's RecordVideo.

An env renders one frame per env step, so ``metadata["render_fps"] = 1 / control_dt`` plays
at real time; but the envs step at 100 Hz to 2 kHz (the cable robot: 8,000 steps in its 4 s
episode). ``RecordVideo`` keeps every frame of an episode in memory (640 x 480 RGB: 0.92 MB
each) until it writes the file, so one frame per step would be 7 GB for the cable robot.
``StridedRecordVideo`` keeps one frame every ``stride`` steps, the smallest stride that brings
the video down to ``max_fps`` (25 by default, the PAL rate: every env's control rate, 100 Hz to
2 kHz, is a multiple of it), and writes the file at ``render_fps / stride`` fps, so the video
still plays at real time. Memory is then 25 frames (23 MB) per simulated second: the cable
robot's 4 s, 101 frames; the longest default episode, the SCARA's 15.6 s, 391 frames (360 MB).
The frames are those at the reset and at every ``stride``-th step after it. (moviepy counts
the frames it writes as int(n / fps * fps), which can round one away: e.g. 11 at 50 fps.)

``record_episodes`` records episodes with the seeds the evaluation used (``seed, seed+1, ...``)
through the same policy, so the videos show the evaluated episodes (the renderer only reads the
simulation state: an episode is the same with or without it; tests/envs/test_render.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from gymnasium.wrappers import RecordVideo

import fo_envs  # noqa: F401  (registers the ids)
from baselines.policies import make_policy
from baselines.runner import resolve_env_kwargs, run_episode

#: the highest frame rate a video is written at (frames are then skipped, not slowed down)
MAX_FPS = 25.0


def require_moviepy() -> None:
    """Raise ``ImportError`` naming the ``video`` extra when moviepy (RecordVideo's writer) is missing."""
    try:
        import moviepy  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "recording videos needs moviepy: pip install -e '.[video]' (the project's video extra)"
        ) from exc


def frame_stride(render_fps: float, max_fps: float = MAX_FPS) -> int:
    """The smallest number of env steps between kept frames so that ``render_fps / stride <= max_fps``."""
    if not (math.isfinite(render_fps) and render_fps > 0):
        raise ValueError(f"render_fps must be finite and > 0, got {render_fps!r}")
    if not (math.isfinite(max_fps) and max_fps > 0):
        raise ValueError(f"max_fps must be finite and > 0, got {max_fps!r}")
    return max(1, math.ceil(render_fps / max_fps - 1e-9))


class StridedRecordVideo(RecordVideo):
    """``RecordVideo`` that keeps one frame every ``stride`` env steps and writes the video at
    ``render_fps / stride`` frames per second, so it plays at real time (see the module docstring).

    ``stride=None`` takes ``frame_stride(render_fps, max_fps)``."""

    def __init__(self, env: gym.Env, video_folder: str, *, stride: int | None = None,
                 max_fps: float = MAX_FPS, **kwargs):
        render_fps = env.metadata.get("render_fps")
        if render_fps is None:
            raise ValueError("the env's metadata has no render_fps; StridedRecordVideo needs it")
        self.stride = frame_stride(render_fps, max_fps) if stride is None else int(stride)
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1 env step, got {stride!r}")
        kwargs.setdefault("fps", render_fps / self.stride)
        super().__init__(env, video_folder, **kwargs)
        self._steps_since_reset = 0

    def reset(self, **kwargs):
        self._steps_since_reset = 0  # before RecordVideo.reset captures the first frame
        return super().reset(**kwargs)

    def step(self, action):
        self._steps_since_reset += 1
        return super().step(action)

    def _capture_frame(self):
        if self._steps_since_reset % self.stride == 0:
            super()._capture_frame()


def record_episodes(
    env_id: str,
    policy_name_or_path: str | Path,
    video_dir: str | Path,
    episodes: int = 1,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    max_fps: float = MAX_FPS,
) -> list[Path]:
    """Record ``episodes`` episodes (seeds ``seed ..``) of a policy as MP4 files in ``video_dir``;
    return their paths. The policy and the env are built as ``baselines.runner.evaluate`` builds them."""
    require_moviepy()
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    kwargs, _ = resolve_env_kwargs(env_id, policy_name_or_path, env_kwargs)
    kwargs["render_mode"] = "rgb_array"
    video_dir = Path(video_dir)
    prefix = env_id.split("/")[-1]
    env = StridedRecordVideo(gym.make(env_id, **kwargs), str(video_dir), max_fps=max_fps,
                             name_prefix=prefix, episode_trigger=lambda _: True)
    try:
        policy = make_policy(policy_name_or_path, env, seed=seed)
        for s in range(int(seed), int(seed) + int(episodes)):
            run_episode(env, policy, s)
    finally:
        env.close()  # writes the last episode's file
    return [video_dir / f"{prefix}-episode-{i}.mp4" for i in range(int(episodes))]
