"""Render the scene with MuJoCo's offscreen renderer for the README (needs an OpenGL backend:
MUJOCO_GL=egl or osmesa; without one, the README simply has no picture).

    MUJOCO_GL=egl tools/venv.sh python tools/render_scene.py [--step 330] [--out docs/images/scene.png]

Runs the scripted expert on the default preset and renders the frame at `--step`.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from modbot.envs import make_env  # noqa: E402
from modbot.expert.scripted import ScriptedExpert  # noqa: E402

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=int, default=330)
    parser.add_argument("--out", default="docs/images/scene.png")
    args = parser.parse_args()
    env = make_env("default")
    expert = ScriptedExpert(env)
    obs, _ = env.reset(seed=0)
    for _ in range(args.step):
        obs, *_ = env.step(expert.act(obs))
    image = env.render()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(out, image)
    print(f"wrote {out} ({image.shape[1]}×{image.shape[0]}) at step {args.step}")
