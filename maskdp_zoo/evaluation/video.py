"""Record one suite episode of a policy as a gif or mp4 that plays at the env's real rate.

GIF stores each frame's time in whole hundredths of a second, and players stretch times
under 2/100 s, so a GIF keeps every n-th frame and shows it for n / fps seconds, with n the
smallest step that makes this a whole number of hundredths, at least 2 (walker, 40 fps:
every 2nd frame for 0.05 s; cheetah, 100 fps: every 2nd for 0.02 s; quadruped, 50 fps:
every frame for 0.02 s). Where no step up to 100 does, frames are picked by time at the
nearest such delay. MP4 keeps every frame at the env's fps.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np


def record(
    policy,
    domain: str,
    task: str,
    kind: str,
    out: str | Path,
    index: int = 0,
    suite=None,
    horizon: int = 60,
    width: int = 160,
    height: int = 120,
) -> dict:
    import importlib.util

    import imageio.v2 as imageio

    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"video output must end in .gif or .mp4; got {out.name!r}")
    if out.suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ValueError("writing .mp4 needs ffmpeg: pip install 'maskdp-zoo[video]' (or write a .gif)")
    kwargs = {"horizon": horizon} if kind == "prompt" else {}
    env = gym.make(
        f"maskdp/{domain}-{task}-{kind}-v0",
        suite=suite,
        render_mode="rgb_array",
        render_width=width,
        render_height=height,
        **kwargs,
    )
    fps = env.metadata["render_fps"]
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(options={"index": index})
    frames, done = [env.render()], False
    while not done:
        action = policy.predict(obs)[0] if hasattr(policy, "predict") else policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(env.render())
        done = terminated or truncated
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    if out.suffix == ".gif":
        picked, delay_cs = gif_frames(len(frames), fps)
        imageio.mimsave(tmp, [frames[i] for i in picked], duration=10.0 * delay_cs, loop=0)
    else:
        imageio.mimsave(tmp, frames, fps=fps)
    tmp.replace(out)
    score = {k: info[k] for k in ("min_distance", "mean_min_distance", "return", "reference_return") if k in info}
    return {"out": str(out), "frames": len(frames), "fps": fps, "shape": list(np.shape(frames[0])), **score}


def gif_frames(count: int, fps: float) -> tuple[list[int], int]:
    """Which of `count` frames recorded at `fps` a GIF shows, and for how many hundredths of a
    second each, so that it plays in real time (see the module docstring)."""
    for step in range(1, 101):
        delay = step * 100.0 / fps
        if delay >= 2.0 - 1e-9 and abs(delay - round(delay)) < 1e-9:
            return list(range(0, count, step)), int(round(delay))
    delay = max(2, round(100.0 / fps))
    n = int(np.floor((count - 1) / fps * 100.0 / delay)) + 1
    return [min(count - 1, int(round(k * delay * fps / 100.0))) for k in range(n)], delay
