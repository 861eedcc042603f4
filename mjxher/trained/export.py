"""`train.py export`: a run's actor and normaliser as a NumPy policy file (`mjxher.trained.policy`).

The file's `layout` says, for the env the run trained on, what each slice of the
observation is, how the goals are read from it, and what an action does, so that
the policy can be driven from another simulator without this package's envs.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

from mjxher.core import networks, normalizer
from mjxher.core.config import ConfigError, TrainConfig
from mjxher.trained.policy import FORMAT, NumpyPolicy


def _part(name: str, start: int, stop: int, meaning: str) -> dict:
    return {"name": name, "slice": [start, stop], "meaning": meaning}


# The object tasks: panda-gym's task of each, and whether its gripper is free.
OBJECT_TASKS = {
    "panda-push": ("PandaPush-v3", False),
    "panda-slide": ("PandaSlide-v3", False),
    "panda-pick-and-place": ("PandaPickAndPlace-v3", True),
}


def _panda_common(
    config: TrainConfig, env, task: str, observation: str, gripper: bool = False
) -> dict:
    """The Panda's action, frame, timing and reference entries of a layout."""
    if config.control == "ee":
        action = {
            "size": 3,
            "meaning": f"end-effector displacement: target = ee position + "
            f"{env.ee_step} m x action (target z clipped to >= 0), reached by "
            "inverse kinematics with the hand pointing down and position-control motors",
            "scale": env.ee_step,
        }
    else:
        action = {
            "size": 7,
            "meaning": f"joint target change: target angles = current + {env.joint_step} "
            "rad x action, driven by position-control motors",
            "scale": env.joint_step,
        }
    if gripper:
        action["size"] += 1
        action["meaning"] += (f"; the last entry: target finger width = current width + "
                              f"{env.finger_step} m x action")  # fmt: skip
        action["finger_step"] = env.finger_step
    return {
        "frame": "world, m: the arm's base at (-0.6, 0, 0), the table's top at z = 0",
        "action": {"low": -1.0, "high": 1.0, **action, "control": config.control},
        "episode_steps": config.steps,
        "substeps": env.n_substeps,
        "timestep": float(env.mj_model.opt.timestep),
        "reference": f"panda-gym {task}: concatenate obs['observation'] ({observation}) "
        "and obs['desired_goal']",
        "success": f"|achieved - desired| < {config.resolved_threshold} after the last step",
    }


def observation_layout(config: TrainConfig, env) -> dict:
    """The named observation slices, goals, action and reference task of `config`'s env."""
    threshold = config.resolved_threshold
    if config.env in ("reacher", "reacher-analytic"):
        gear = [float(g) for g in env.mj_model.actuator_gear[:, 0]]
        return {
            "observation": [
                _part("cos_q", 0, 2, "cos of the two joint angles"),
                _part("sin_q", 2, 4, "sin of the two joint angles"),
                _part("target_xy", 4, 6, "the target's x, y in m (the desired goal)"),
                _part("dq", 6, 8, "the two joint velocities in rad/s"),
                _part("fingertip_minus_target", 8, 10, "fingertip xy - target xy in m"),
            ],
            "desired_goal": ["target_xy"],
            "achieved_goal": ["target_xy", "fingertip_minus_target"],  # their sum
            "action": {
                "size": 2,
                "low": -1.0,
                "high": 1.0,
                "meaning": "motor controls of joint0 and joint1: torque = gear x action",
                "gear": gear,
            },
            "episode_steps": config.steps,
            "frame_skip": env.frame_skip,
            "timestep": float(env.mj_model.opt.timestep),
            "reference": "Gymnasium Reacher-v5 (MuJoCo): its 10-D observation as is",
            "success": f"|achieved - desired| < {threshold} after the last step",
        }
    if config.env in ("panda-reach", "panda-reach-analytic"):
        return {
            "observation": [
                _part("ee_position", 0, 3, "the end effector (grasp point) in world m"),
                _part("ee_velocity", 3, 6, "end-effector linear velocity in m/s"),
                _part("desired_goal", 6, 9, "the goal in world m"),
            ],
            "desired_goal": ["desired_goal"],
            "achieved_goal": ["ee_position"],
            **_panda_common(config, env, "PandaReach-v3", "ee position, ee velocity"),
        }
    if config.env in OBJECT_TASKS:
        task, gripper = OBJECT_TASKS[config.env]
        parts = [
            ("ee_position", 3, "the end effector (grasp point) in world m"),
            ("ee_velocity", 3, "end-effector linear velocity in m/s"),
            *([("finger_width", 1, "the distance between the fingers in m")] if gripper else []),
            ("object_position", 3, "the object's centre in world m"),
            ("object_rotation", 3, "the object's roll, pitch, yaw in rad (PyBullet's euler)"),
            ("object_velocity", 3, "the object's linear velocity in world m/s"),
            ("object_angular_velocity", 3, "the object's angular velocity in world rad/s"),
            ("desired_goal", 3, "the goal for the object's centre in world m"),
        ]
        observation, start = [], 0
        for name, width, meaning in parts:
            observation.append(_part(name, start, start + width, meaning))
            start += width
        if start != env.observation_size:
            raise ConfigError(f"the {config.env} layout covers {start} of the env's "
                              f"{env.observation_size} observation entries")  # fmt: skip
        return {
            "observation": observation,
            "desired_goal": ["desired_goal"],
            "achieved_goal": ["object_position"],
            **_panda_common(
                config,
                env,
                task,
                ", ".join(name for name, _, _ in parts[:-1]).replace("_", " "),
                gripper,
            ),
        }
    raise ConfigError(f"no observation layout is known for env {config.env!r}")


def numpy_policy(config: TrainConfig, actor_params, obs_stats, provenance: dict) -> NumpyPolicy:
    """The NumPy policy of a run's actor parameters and normaliser statistics."""
    env = config.make_env()
    params = actor_params["params"]
    mlp = params["MLP_0"]

    def dense(layer) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(layer["kernel"], np.float32), np.asarray(layer["bias"], np.float32))

    hidden = tuple(dense(mlp[f"Dense_{i}"]) for i in range(len(config.hidden_sizes)))
    layout = {
        "format": FORMAT,
        "env": config.env,
        "threshold": config.resolved_threshold,
        **observation_layout(config, env),
        "normalizer": {
            "enabled": config.normalize_observations,
            "formula": "clip((clip(obs, -clip_raw, clip_raw) - mean) / std, -clip, clip), std "
            "= sqrt(m2 / count + eps^2), or 1 while count is 0",
            "clip_raw": normalizer.CLIP_RAW,
            "clip": normalizer.CLIP_NORMALIZED,
            "eps": normalizer.EPS,
        },
        "network": {
            "hidden_sizes": list(config.hidden_sizes),
            "activation": "relu",
            "hidden_dtype_trained": config.hidden_dtype,
            "output": "deterministic action tanh(x @ mu_kernel + mu_bias)",
            "sigma_bounds": [networks.SIGMA_MIN, networks.SIGMA_MAX],
        },
        "provenance": provenance,
    }
    size = env.observation_size
    return NumpyPolicy(
        hidden=hidden,
        mu=dense(params["mu"]),
        sigma=dense(params["sigma"]),
        obs_count=np.asarray(obs_stats["count"], np.float32).reshape(()),
        obs_mean=np.asarray(obs_stats["mean"], np.float32).reshape(size),
        obs_m2=np.asarray(obs_stats["m2"], np.float32).reshape(size),
        layout=layout,
    )


@dataclasses.dataclass(frozen=True)
class ExportConfig:
    """Write a run's trained policy as plain arrays with a NumPy forward pass."""

    run_dir: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="RUN_DIR")]
    """A run directory (config.json, checkpoints/) or a sweep directory (sweep.json)."""
    out: Annotated[Path | None, tyro.conf.arg(aliases=("-o",))] = None
    """The .npz file to write (default: policy-epochE.npz in RUN_DIR, policy-runI-epochE.npz
    in a sweep directory)."""
    epoch: int | None = None
    """The checkpointed epoch to export (default: the last)."""
    run: int | None = None
    """In a sweep directory: the run's index (its `run` column in results.csv)."""


def main(config: ExportConfig, print_fn=print) -> int:
    from mjxher.trained.evaluate import find_run, restore_policy

    run = find_run(config.run_dir, config.run)
    restored = restore_policy(run, config.epoch)
    policy = numpy_policy(run.config, restored.actor_params, restored.obs_stats,
                          restored.provenance())  # fmt: skip
    out = config.out
    if out is None:  # beside the checkpoints it came from, not in the working folder
        run_part = "" if config.run is None else f"run{config.run}-"
        out = Path(config.run_dir) / f"policy-{run_part}epoch{restored.epoch}.npz"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        policy.save(out)
    except OSError as error:
        raise ConfigError(
            f"cannot write {out}: {error.strerror or error}; choose another --out"
        ) from None
    layout = policy.layout
    parts = ", ".join(f"{p['name']} {p['slice'][0]}:{p['slice'][1]}" for p in layout["observation"])
    print_fn(f"wrote {out}: {run.label}, epoch {restored.epoch}, env {layout['env']}, "
             f"threshold {layout['threshold']}")  # fmt: skip
    print_fn(f"  observation ({policy.observation_size}): {parts}")
    print_fn(f"  action ({policy.action_size}, in [-1, 1]): {layout['action']['meaning']}")
    if run.config.hidden_dtype != "float32":
        print(f"note: the run trained with {run.config.hidden_dtype} hidden layers; the "
              "NumPy policy computes in float32", file=sys.stderr)  # fmt: skip
    return 0
