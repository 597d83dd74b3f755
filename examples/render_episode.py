"""Render one episode of the fuzzy cascade to a video.

The env draws itself headless (``render_mode="rgb_array"``: numpy, no window); the frames go to
an MP4 through moviepy (the video extra) or, without it, to PNG files (matplotlib, the plot
extra). ``truck-env eval --video DIR`` does the same for the first cases of a suite.

    python examples/render_episode.py                       # the paper's first case, every frame
    python examples/render_episode.py --quick               # every 8th frame (what CI runs)
    python examples/render_episode.py --state -40 170 20 15 # another start (x, y, alpha, beta)
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import gymnasium as gym

import truck_env  # noqa: F401  (registers the env id)
from truck_env.policies import FLCTPolicy


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="every 8th frame (CI)")
    p.add_argument("--state", nargs=4, type=float, default=(80.0, 180.0, 60.0, 30.0),
                   metavar=("X", "Y", "ALPHA", "BETA"), help="start state (Fig 9's)")  # fmt: skip
    p.add_argument("--out", default="out/render_episode", help="output directory")
    args = p.parse_args(argv)
    every = 8 if args.quick else 1

    env = gym.make("truck_env/TruckTrailer-v0", action_mode="setpoint", render_mode="rgb_array")
    policy = FLCTPolicy()  # FLC_T gives the setpoint; the env's FLC_C steers to it
    obs, info = env.reset(seed=0, options={"state": tuple(args.state)})
    frames = [env.render()]
    done = False
    while not done:
        action, _ = policy.predict(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if done or info["steps"] % every == 0:
            frames.append(env.render())
    env.close()
    print(f"{info['outcome']} after {info['steps']} steps; {len(frames)} frames "
          f"of {frames[0].shape[1]}x{frames[0].shape[0]}")  # fmt: skip

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fps = env.metadata["render_fps"] // every
    if importlib.util.find_spec("moviepy") is not None:
        from moviepy import ImageSequenceClip

        path = out / "episode.mp4"
        ImageSequenceClip(frames, fps=max(fps, 1)).write_videofile(str(path), logger=None)
        print(f"wrote {path}")
        return 0
    import matplotlib.pyplot as plt

    for i, frame in enumerate(frames):
        plt.imsave(out / f"frame_{i:04d}.png", frame)
    print(f"wrote {len(frames)} PNG frames to {out} (pip install 'truck-env[video]' for an MP4)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
