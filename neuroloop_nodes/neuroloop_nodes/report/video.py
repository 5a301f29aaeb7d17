"""The final policy of a run on video: deterministic evaluation episodes rendered offscreen.

``render_run_video(run_dir, out)`` loads the run's ``checkpoint.pt``, plays
``n_episodes`` deterministic episodes on the evaluation seeds (``eval.seed``,
``eval.seed + 1``, ... as the run's own evaluations) and writes an animated
GIF (imageio). MuJoCo picks its OpenGL backend when it is imported, so the
rendering runs in a child process (``python -m neuroloop_nodes.report.video``)
with ``MUJOCO_GL`` set: EGL first, then OSMesa; the first that works wins.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from neuroloop_nodes.configbase import ConfigError, ConfigSection, add_config_options, check_range, config_from_options

BACKENDS = ("egl", "osmesa")
# gymnasium-robotics' Fetch camera (fetch_env.DEFAULT_CAMERA_CONFIG), a little closer.
CAMERA = {"distance": 1.9, "azimuth": 132.0, "elevation": -18.0, "lookat": (1.3, 0.75, 0.55)}


class VideoError(RuntimeError):
    pass


@dataclass
class VideoConfig(ConfigSection):
    """The final policy's video (the report page's and this module's command line)."""

    episodes: int = 2  # deterministic episodes on the run's evaluation seeds
    width: int = 320  # pixels
    height: int = 240  # pixels
    stride: int = 2  # render every n-th env step

    def validate(self) -> None:
        for name in ("episodes", "width", "height", "stride"):
            check_range(name, getattr(self, name), 1)


def render_run_video(run_dir: str | Path, out: str | Path, video: VideoConfig | None = None,
                     timeout_s: float = 300.0) -> dict:
    """Render in a child process; returns {"path", "backend", "frames", "successes", "seeds"}.

    Raises VideoError with every backend's reason when none works."""
    v = video or VideoConfig()
    errors = []
    gl = os.environ.get("MUJOCO_GL")
    for backend in ([gl] if gl else []) + [b for b in BACKENDS if b != gl]:
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        cmd = [sys.executable, "-m", "neuroloop_nodes.report.video", str(run_dir), str(out), "--episodes", str(v.episodes),
               "--width", str(v.width), "--height", str(v.height), "--stride", str(v.stride)]
        try:
            p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            errors.append(f"{backend}: no video within {timeout_s:.0f} s")
            continue
        if p.returncode == 0:
            return json.loads(p.stdout.strip().splitlines()[-1])
        tail = (p.stderr.strip().splitlines() or ["exit code %d" % p.returncode])[-1]
        errors.append(f"{backend}: {tail}")
    raise VideoError("; ".join(errors))


def _policy_from_checkpoint(run_dir: Path):
    # lazy: agent.config loads numpy; importing this module does not
    from neuroloop_nodes.agent.config import LearnerConfig
    # lazy: agent.learner loads torch and numpy; importing this module does not
    from neuroloop_nodes.agent.learner import EnvSpec, Learner

    ckpt = Learner.read_learner_checkpoint(run_dir / "checkpoint.pt")
    cfg = LearnerConfig.from_dict(ckpt["config"])
    cfg.replay.capacity = 1000  # only the actor is needed; the buffer is not loaded
    ckpt["replay"] = None
    learner = Learner(cfg, EnvSpec.for_env_id(cfg.env_id, cfg.max_episode_steps))
    learner.load_state_dict(ckpt, strict_config=False)
    return cfg, learner


def _render(ns: argparse.Namespace) -> dict:
    # imageio only when a video is rendered
    import imageio.v3 as iio
    # MuJoCo only where the simulator runs (it fixes its GL backend when imported)
    import mujoco
    # numpy only here: importing this module stays numpy-free
    import numpy as np
    # Pillow only when a video is rendered
    from PIL import Image, ImageDraw

    # lazy: sim.fetch loads numpy; importing this module does not
    from neuroloop_nodes.sim.fetch import make_env

    run_dir = Path(ns.run_dir)
    cfg, learner = _policy_from_checkpoint(run_dir)
    env = make_env(cfg.env_id, cfg.max_episode_steps)
    policy = learner.policy(explore=False)
    renderer = mujoco.Renderer(env.raw.model, ns.height, ns.width)
    cam = mujoco.MjvCamera()
    cam.distance, cam.azimuth, cam.elevation = CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"]
    cam.lookat[:] = CAMERA["lookat"]
    frames, successes, seeds = [], [], []

    def frame(k: int, t: int, seed: int, done: bool | None) -> None:
        if hasattr(env.raw, "_render_callback"):
            env.raw._render_callback()  # moves the goal marker to this episode's goal
        renderer.update_scene(env.raw.data, camera=cam)
        img = Image.fromarray(renderer.render())
        d = ImageDraw.Draw(img)
        text = f"episode {k + 1} (seed {seed}) step {t}"
        if done is not None:
            text += "  SUCCESS" if done else "  not solved"
        d.rectangle([0, 0, ns.width, 14], fill=(0, 0, 0))
        d.text((4, 2), text, fill=(255, 255, 255))
        frames.append(np.asarray(img))

    for k in range(ns.episodes):
        seed = int(cfg.eval.seed) + k
        seeds.append(seed)
        step = [0]

        def acting(o, ag, g, k=k, seed=seed):
            if step[0] % ns.stride == 0:
                frame(k, step[0], seed, None)
            step[0] += 1
            return policy(o, ag, g)

        ep = env.rollout(acting, seed=seed, source="evaluation")
        ok = bool(ep.successes[-1])
        successes.append(ok)
        for _ in range(4):  # hold the last frame a moment
            frame(k, ep.n_steps, seed, ok)
    env.close()
    out = Path(ns.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, np.stack(frames), extension=".gif", duration=80 * ns.stride, loop=0)
    return {"path": str(out), "backend": os.environ.get("MUJOCO_GL", ""), "frames": len(frames),
            "successes": successes, "seeds": seeds, "policy_version": int(learner.version),
            "env_steps": int(learner.env_steps)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="render a run's final policy (checkpoint.pt) to an animated GIF")
    ap.add_argument("run_dir")
    ap.add_argument("out")
    add_config_options(ap, VideoConfig, "video")
    ns = ap.parse_args(argv)
    try:
        v = config_from_options(ns, VideoConfig)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(_render(argparse.Namespace(**{**vars(ns), **v.to_dict()}))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
