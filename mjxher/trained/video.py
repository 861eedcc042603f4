"""Videos of a policy: episodes stepped in our env, drawn by MuJoCo's own renderer.

MuJoCo picks its OpenGL backend from MUJOCO_GL when it is first imported (train.py sets
egl where there is no display and MUJOCO_GL is unset):
`MUJOCO_GL=egl` renders off-screen with a GPU's driver (libEGL from the NVIDIA
driver) or, on a CPU, with Mesa's software EGL (Debian: libegl1 and libegl-mesa0);
`MUJOCO_GL=osmesa` uses Mesa's OSMesa (Debian: libosmesa6). Files are written with
imageio: a .gif through Pillow, a .mp4 through imageio-ffmpeg.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import jax
import numpy as np

from mjxher.core.config import ConfigError

SUFFIXES = (".gif", ".mp4")
# A free camera per task: (lookat, distance, azimuth, elevation).
CAMERAS = {
    "reacher": ((0.0, 0.0, 0.0), 0.75, 90.0, -90.0),
    "panda": ((-0.15, 0.0, 0.15), 1.35, 150.0, -25.0),
}
# The goal's success region, translucent: green while the achieved goal is inside it.
INSIDE_RGBA, OUTSIDE_RGBA = (0.1, 0.85, 0.2, 0.35), (0.95, 0.55, 0.1, 0.3)


def check_video(path: Path, episodes: int, size: tuple[int, int]) -> None:
    """Refuse, before anything is compiled, a video that cannot be written or rendered."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError(f"--video {path}: write a {' or '.join(SUFFIXES)} file")
    if episodes < 1:
        raise ConfigError(f"--video-episodes must be >= 1, got {episodes}")
    if min(size) < 16:
        raise ConfigError(f"--video-size must be at least 16 x 16 pixels, got {size}")
    if importlib.util.find_spec("imageio") is None:
        raise ConfigError("writing a video needs imageio: pip install imageio")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ConfigError("writing a .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg "
                          "(or write a .gif)")  # fmt: skip
    _check_opengl()


def _check_opengl() -> None:
    import mujoco

    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()
    except Exception as error:  # noqa: BLE001  (each backend fails in its own way)
        backend = os.environ.get("MUJOCO_GL") or "glfw, which needs a display"
        raise ConfigError(
            f"MuJoCo cannot render (MUJOCO_GL: {backend}; {type(error).__name__}). MUJOCO_GL=egl "
            "needs a GPU driver, or Debian's libegl1 and libegl-mesa0 on a CPU; "
            "MUJOCO_GL=osmesa needs Debian's libosmesa6"
        ) from None


def rollout_states(policy, episodes: int, seed: int):
    """Deterministic episodes in our env: joint positions `[n, steps + 1, nq]` and
    observations `[n, steps + 1, obs]` (index 0 after the reset)."""
    config = policy.run.config
    env = config.make_env()
    from mjxher.core.rollout import rollout_from
    from mjxher.core.trainer import Trainer

    sac, sac_state = Trainer(config).sac, policy.sac_state()

    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, episodes))
        act = lambda obs, _: sac.act(sac_state, obs, None)  # noqa: E731
        record = lambda state: (state.pipeline_state.qpos, state.obs)  # noqa: E731
        return rollout_from(env, act, state, config.steps, record)[1]

    qpos, obs = jax.jit(run)(jax.random.PRNGKey(seed))
    return env, np.asarray(qpos), np.asarray(obs)


def render_episodes(policy, episodes: int = 3, seed: int = 0, size=(320, 320)):
    """Frames `[frames, height, width, 3]` of deterministic episodes, and their rate (fps)."""
    import mujoco

    env, qpos, obs = rollout_states(policy, episodes, seed)
    model = env.mj_model
    width, height = size
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    target = model.body("target").id
    threshold = policy.run.config.resolved_threshold
    achieved, desired = np.asarray(env.achieved_goal(obs)), np.asarray(env.desired_goal(obs))
    inside = np.linalg.norm(achieved - desired, axis=-1) < threshold

    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    lookat, camera.distance, camera.azimuth, camera.elevation = CAMERAS[
        "panda" if policy.run.config.env.startswith("panda") else "reacher"
    ]
    camera.lookat[:] = lookat
    frames = []
    with mujoco.Renderer(model, height, width) as renderer:
        for episode in range(episodes):
            for t in range(qpos.shape[1]):
                data.qpos[:] = qpos[episode, t]
                if model.nmocap:
                    data.mocap_pos[0] = desired[episode, t]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera)
                _add_sphere(renderer.scene, data.xpos[target], threshold,
                            INSIDE_RGBA if inside[episode, t] else OUTSIDE_RGBA)  # fmt: skip
                frames.append(renderer.render().copy())
    seconds_per_step = float(model.opt.timestep) * getattr(
        env, "frame_skip", getattr(env, "n_substeps", 1)
    )
    return np.stack(frames), 1.0 / seconds_per_step


def _add_sphere(scene, position, radius: float, rgba) -> None:
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0.0, 0.0]),
        np.asarray(position, np.float64), np.eye(3).ravel(), np.asarray(rgba, np.float32),
    )  # fmt: skip
    scene.ngeom += 1


def write_video(path: Path, frames: np.ndarray, fps: float) -> None:
    """A .gif (looping) or .mp4 of `frames` at `fps` frames per second."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    else:
        iio.imwrite(path, frames, plugin="FFMPEG", fps=fps, codec="libx264",
                    macro_block_size=16)  # fmt: skip
