"""Record one suite episode of a policy as a gif or mp4, at the env's real frame rate."""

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
    import imageio.v2 as imageio

    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"video output must end in .gif or .mp4; got {out.name!r}")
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
        imageio.mimsave(tmp, frames, duration=1000.0 / fps, loop=0)
    else:
        imageio.mimsave(tmp, frames, fps=fps)
    tmp.replace(out)
    score = {k: info[k] for k in ("min_distance", "mean_min_distance", "return", "reference_return") if k in info}
    return {"out": str(out), "frames": len(frames), "fps": fps, "shape": list(np.shape(frames[0])), **score}
