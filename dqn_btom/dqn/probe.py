"""A supervised image model on the Q-network's backbone: targets regressed (squared error) and binary
labels classified (logistic loss) from single images, no reinforcement learning. It measures what an
image allows (a perception probe) and serves as a perception of its own for whoever needs one; what the
outputs mean is the caller's."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from dqn_btom import presets
from dqn_btom.dqn.networks import IMAGE_KEY, NetworkConfig, QNetwork


@dataclass(frozen=True)
class ProbeTraining:
    """How a probe is fitted: Adam at ``learning_rate``, lowered by ``late_factor`` for the last
    ``late_share`` of the ``epochs``; ``label_weight`` weighs the logistic loss against the squared one."""

    epochs: int = 20
    batch_size: int = 64
    learning_rate: float = 1e-3
    late_factor: float = 0.3
    late_share: float = 0.3
    label_weight: float = 0.3

    def __post_init__(self) -> None:
        presets.require_finite(self, "probe")
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError("probe epochs and batch_size must be >= 1")
        if not (self.learning_rate > 0 and self.late_factor > 0 and 0 <= self.late_share <= 1):
            raise ValueError("probe learning_rate and late_factor must be > 0, late_share in [0, 1]")


class ImageProbe:
    """The backbone of ``network`` and ``regressed + labels`` linear outputs on an image of
    ``image_shape`` (H, W, C, uint8): the first ``regressed`` outputs are values, the rest logits."""

    def __init__(
        self,
        image_shape: tuple[int, int, int],
        regressed: int,
        labels: int = 0,
        network: NetworkConfig | None = None,
        seed: int = 0,
    ) -> None:
        """``seed`` draws the initial weights."""
        self.image_shape, self.regressed, self.labels = tuple(int(s) for s in image_shape), regressed, labels
        self.network = network or NetworkConfig()
        torch.manual_seed(seed)
        space = gym.spaces.Dict({IMAGE_KEY: gym.spaces.Box(0, 255, self.image_shape, np.uint8)})
        self.net = QNetwork(space, regressed + labels, self.network)

    def fit(
        self,
        images: np.ndarray,
        values: np.ndarray,
        labels: np.ndarray | None = None,
        training: ProbeTraining | None = None,
        seed: int = 0,
        score: Callable[[ImageProbe], float] | None = None,
    ) -> list[float]:
        """Fit on ``images`` (N, H, W, C) to ``values`` (N, regressed) and ``labels`` (N, labels; 0/1);
        ``seed`` orders the batches. With ``score`` (lower is better, on frames of the caller's, not these)
        the weights after each epoch of the late learning rate are scored and the best kept, as a run keeps
        its best checkpoint; returns the scores."""
        t = training or ProbeTraining()
        rng = np.random.default_rng(seed)
        count = len(images)
        values_t = torch.from_numpy(np.asarray(values, np.float32).reshape(count, self.regressed))
        labels = np.zeros((count, 0)) if labels is None else labels
        labels_t = torch.from_numpy(np.asarray(labels, np.float32).reshape(count, self.labels))
        optimizer = torch.optim.Adam(self.net.parameters(), lr=t.learning_rate)
        late = int(t.epochs * (1 - t.late_share))
        scores: list[float] = []
        best: dict[str, torch.Tensor] | None = None
        self.net.train()
        for epoch in range(t.epochs):
            if epoch == late:
                for group in optimizer.param_groups:
                    group["lr"] = t.learning_rate * t.late_factor
            for batch in np.array_split(rng.permutation(len(images)), max(len(images) // t.batch_size, 1)):
                out = self.net({IMAGE_KEY: torch.from_numpy(images[batch])})
                loss = torch.nn.functional.mse_loss(out[:, : self.regressed], values_t[batch])
                if self.labels:
                    loss = loss + t.label_weight * torch.nn.functional.binary_cross_entropy_with_logits(
                        out[:, self.regressed :], labels_t[batch]
                    )
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
            if score is not None and epoch >= late:
                self.net.eval()
                scores.append(float(score(self)))
                if scores[-1] <= min(scores):
                    best = {k: v.detach().clone() for k, v in self.net.state_dict().items()}
                self.net.train()
        if best is not None:
            self.net.load_state_dict(best)
        self.net.eval()
        return scores

    def predict(self, images: np.ndarray, batch: int = 512) -> tuple[np.ndarray, np.ndarray]:
        """The regressed values (N, regressed) and the labels' probabilities (N, labels)."""
        outs = []
        with torch.inference_mode():
            for first in range(0, len(images), batch):
                outs.append(self.net({IMAGE_KEY: torch.from_numpy(images[first : first + batch])}).numpy())
        out = np.concatenate(outs) if outs else np.zeros((0, self.regressed + self.labels), np.float32)
        return out[:, : self.regressed].astype(np.float64), 1.0 / (1.0 + np.exp(-out[:, self.regressed :]))

    def state(self) -> dict[str, Any]:
        """What :meth:`from_state` rebuilds it from (a checkpoint's payload entry)."""
        return {
            "image_shape": list(self.image_shape),
            "regressed": self.regressed,
            "labels": self.labels,
            "network": asdict(self.network),
            "weights": self.net.state_dict(),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], where: str) -> ImageProbe:
        network = presets.build(NetworkConfig, state["network"], f"{where}.network")
        probe = cls(tuple(state["image_shape"]), int(state["regressed"]), int(state["labels"]), network)
        weights = {k: torch.as_tensor(v) for k, v in state["weights"].items()}
        probe.net.load_state_dict(weights)
        probe.net.eval()
        return probe
