"""Training stage: running mean/std observation normalization with a std floor, as the original
code ran it (std floored at 0.01, result clipped to ±5), saved with the policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class ObservationNormalizer:
    def __init__(self, size: int, std_floor: float = 0.01, clip: float = 5.0,
                 enabled: bool = True):
        self.enabled = enabled
        self.enabled_updates = True  # adaptation freezes the statistics the frozen agents know
        self.std_floor, self.clip = std_floor, clip
        self.count = 0
        self.mean = np.zeros(size)
        self.m2 = np.zeros(size)  # sum of squared deviations (Welford)
        self._std: np.ndarray | None = None  # cached between updates (evaluation never updates)

    def update(self, obs: np.ndarray) -> None:
        if not (self.enabled and self.enabled_updates):
            return
        self.count += 1
        self._std = None
        delta = obs - self.mean
        self.mean += delta / self.count
        self.m2 += delta * (obs - self.mean)

    @property
    def std(self) -> np.ndarray:
        var = self.m2 / self.count if self.count > 1 else np.ones_like(self.mean)
        return np.maximum(np.sqrt(var), self.std_floor)

    def cached_std(self) -> np.ndarray:
        """`std`, computed once per update: a new array after each update, the same one between
        (compiled actors hold it; `mean` is updated in place)."""
        if self._std is None:
            self._std = self.std
        return self._std

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return obs.astype(np.float32)
        x = np.subtract(obs, self.mean)
        np.divide(x, self.cached_std(), out=x)
        np.minimum(np.maximum(x, -self.clip, out=x), self.clip, out=x)  # np.clip is slower
        return x.astype(np.float32)

    def state(self) -> dict[str, np.ndarray]:
        return {"count": np.array(self.count), "mean": self.mean, "m2": self.m2,
                "std_floor": np.array(self.std_floor), "clip": np.array(self.clip),
                "enabled": np.array(self.enabled)}

    def save(self, path: Path) -> None:
        np.savez(path, **self.state())

    @staticmethod
    def load(path: Path, dim: int | None = None) -> "ObservationNormalizer":
        """A saved normalizer; with `dim`, one for observations of that size only."""
        from modbot.errors import UserError
        from modbot.train.checkpoint_files import read_npz

        data = read_npz(path, ("count", "mean", "m2", "std_floor", "clip", "enabled"),
                        "an observation normalizer")
        size = data["mean"].shape
        if len(size) != 1 or data["m2"].shape != size or (dim is not None and size[0] != dim):
            raise UserError(f"{path}: a normalizer for observations of shape {size}, but this "
                            f"run's observation has {dim} entries; the checkpoint belongs to "
                            "another env or is damaged.")
        norm = ObservationNormalizer(len(data["mean"]), float(data["std_floor"]),
                                     float(data["clip"]), bool(data["enabled"]))
        norm.count, norm.mean, norm.m2 = int(data["count"]), data["mean"].copy(), data["m2"].copy()
        norm._std = None
        return norm
