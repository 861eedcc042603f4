"""A trained actor as plain NumPy: load an exported `.npz` and act, with no JAX.

`python train.py export RUN_DIR --out policy.npz` writes the file. It holds the
actor's layers, the observation normaliser's running statistics, and a JSON
`layout` that says what the policy expects: which slices of the observation mean
what, where the goal sits, what an action does and at what scale, the env and its
success threshold. This module imports nothing but NumPy, so the policy runs in any
simulator (Gymnasium, panda-gym) or on a robot's computer:

    policy = NumpyPolicy.load("policy.npz")
    action = policy(observation)  # observation with the goal, in the env's layout

It computes in float32, as training did; for a run trained with bfloat16 hidden
layers it gives the float32 network's actions, close to but not bit-equal with the
trained program's.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

FORMAT = "mjxher-policy-1"


@dataclasses.dataclass(frozen=True)
class NumpyPolicy:
    """The deterministic policy tanh(mu(normalise(obs))) of a trained SAC actor."""

    hidden: tuple[tuple[np.ndarray, np.ndarray], ...]  # (kernel [in, out], bias [out]) each
    mu: tuple[np.ndarray, np.ndarray]
    sigma: tuple[np.ndarray, np.ndarray]
    obs_count: np.ndarray  # running count, mean and sum of squared deviations
    obs_mean: np.ndarray
    obs_m2: np.ndarray
    layout: dict

    @classmethod
    def load(cls, path: str | Path) -> NumpyPolicy:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.asarray(data[name]) for name in data.files}
        layout = json.loads(str(arrays.pop("layout")))
        if layout.get("format") != FORMAT:
            raise ValueError(f"{path} is not an exported mjxher policy ({FORMAT})")
        depth = len(layout["network"]["hidden_sizes"])
        hidden = tuple(
            (arrays[f"hidden_{i}_kernel"], arrays[f"hidden_{i}_bias"]) for i in range(depth)
        )
        return cls(
            hidden=hidden,
            mu=(arrays["mu_kernel"], arrays["mu_bias"]),
            sigma=(arrays["sigma_kernel"], arrays["sigma_bias"]),
            obs_count=arrays["obs_count"],
            obs_mean=arrays["obs_mean"],
            obs_m2=arrays["obs_m2"],
            layout=layout,
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything the file holds, by name (the layout as a JSON string)."""
        out = {}
        for i, (kernel, bias) in enumerate(self.hidden):
            out[f"hidden_{i}_kernel"], out[f"hidden_{i}_bias"] = kernel, bias
        out["mu_kernel"], out["mu_bias"] = self.mu
        out["sigma_kernel"], out["sigma_bias"] = self.sigma
        out["obs_count"], out["obs_mean"], out["obs_m2"] = (
            self.obs_count, self.obs_mean, self.obs_m2
        )  # fmt: skip
        out["layout"] = np.array(json.dumps(self.layout, indent=1))
        return out

    def save(self, path: str | Path) -> None:
        with open(path, "wb") as file:  # np.savez would append .npz to another suffix
            np.savez(file, **self.arrays())

    @property
    def observation_size(self) -> int:
        return int(self.obs_mean.shape[-1])

    @property
    def action_size(self) -> int:
        return int(self.mu[1].shape[-1])

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The network's input: clipped, standardised by the running moments, clipped."""
        norm = self.layout["normalizer"]
        obs = np.asarray(obs, np.float32)
        if not norm["enabled"]:
            return obs
        eps, clip_raw, clip = (np.float32(norm[name]) for name in ("eps", "clip_raw", "clip"))
        variance = self.obs_m2 / np.maximum(self.obs_count, np.float32(1.0))
        # Before any data the normaliser is the identity (mean 0, std 1).
        std = np.sqrt(variance + eps**2) if self.obs_count > 0 else np.float32(1.0)
        obs = np.clip(obs, -clip_raw, clip_raw)
        return np.clip((obs - self.obs_mean) / std, -clip, clip)

    def _features(self, obs: np.ndarray) -> np.ndarray:
        x = self.normalize(obs)
        for kernel, bias in self.hidden:
            x = np.maximum(x @ kernel + bias, np.float32(0.0))  # ReLU
        return x

    def mean_and_std(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Gaussian's mu and sigma before tanh squashing, `[..., action_size]` each."""
        x = self._features(obs)
        mu = x @ self.mu[0] + self.mu[1]
        sigma_min, sigma_max = self.layout["network"]["sigma_bounds"]
        sigma = np.logaddexp(np.float32(0.0), x @ self.sigma[0] + self.sigma[1])  # softplus
        return mu, np.clip(sigma, np.float32(sigma_min), np.float32(sigma_max))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action tanh(mu) in [-1, 1], for one observation or a batch."""
        return np.tanh(self._features(obs) @ self.mu[0] + self.mu[1])

    def part(self, obs: np.ndarray, name: str) -> np.ndarray:
        """The observation's slice called `name` (see the layout), `[..., width]`."""
        for entry in self.layout["observation"]:
            if entry["name"] == name:
                start, stop = entry["slice"]
                return np.asarray(obs)[..., start:stop]
        raise KeyError(f"the layout has no observation part {name!r}")

    def desired_goal(self, obs: np.ndarray) -> np.ndarray:
        """The goal written in the observation."""
        return sum(self.part(obs, name) for name in self.layout["desired_goal"])

    def achieved_goal(self, obs: np.ndarray) -> np.ndarray:
        """The goal that the state behind the observation achieves (a sum of its parts)."""
        return sum(self.part(obs, name) for name in self.layout["achieved_goal"])

    def success(self, obs: np.ndarray) -> np.ndarray:
        """Whether the achieved goal lies within the threshold of the desired one."""
        distance = np.linalg.norm(self.achieved_goal(obs) - self.desired_goal(obs), axis=-1)
        return distance < self.layout["threshold"]

    def observation(self, **parts: np.ndarray) -> np.ndarray:
        """An observation assembled from its named parts (the layout's names)."""
        entries = self.layout["observation"]
        missing = [entry["name"] for entry in entries if entry["name"] not in parts]
        if missing:
            raise ValueError(f"missing observation parts: {', '.join(missing)}")
        return np.concatenate(
            [np.asarray(parts[entry["name"]], np.float32) for entry in entries], axis=-1
        )
