"""The numpy actor and critic: tanh MLPs whose weights are views into the engine's flat vector.

Forward and backward passes of the PPO update (:mod:`rl.numpy_backend.engine`)
in torch's layout (``y = x W^T + b``): the matrix products and ``tanh`` in
numpy, the ``tanh`` derivative and bias sums of the stacked pair in numba
(:mod:`rl.numpy_backend.kernels`). Shapes: ``B`` samples, ``n_act`` action
dimensions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import kernels

__all__ = ["MLP", "PairNets", "StackedNets"]


class MLP:
    """A tanh MLP whose weights are views into a flat parameter vector (torch layout, ``y = x W^T + b``)."""

    def __init__(
        self,
        layers: list[tuple[np.ndarray, np.ndarray]],
        grads: list[tuple[np.ndarray, np.ndarray]],
    ):
        self.layers = layers
        self.grads = grads

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Output and the activations (input, then each hidden layer's output) for the backward pass."""
        acts = [x]
        for W, b in self.layers[:-1]:
            x = x @ W.T
            x += b
            np.tanh(x, out=x)
            acts.append(x)
        W, b = self.layers[-1]
        y = x @ W.T
        y += b
        return y, acts

    def backward(self, dy: np.ndarray, acts: list[np.ndarray]) -> None:
        """Write d(loss)/d(weights) into the gradient views, from d(loss)/d(output) ``dy``."""
        for i in range(len(self.layers) - 1, -1, -1):
            W, _ = self.layers[i]
            gW, gb = self.grads[i]
            a = acts[i]
            np.matmul(dy.T, a, out=gW)
            np.sum(dy, axis=0, out=gb)
            if i:
                dy = dy @ W
                dy *= 1.0 - a * a


class PairNets:
    """Actor and critic as two :class:`MLP` (any widths; the general case)."""

    def __init__(self, actor: MLP, critic: MLP):
        self.actor, self.critic = actor, critic

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
        """(action means (B, n_act), values (B,), what the backward pass needs)."""
        mu, acts_pi = self.actor.forward(x)
        value, acts_vf = self.critic.forward(x)
        return mu, value[:, 0], (acts_pi, acts_vf)

    def output_grads(self, n: int) -> tuple[Any, np.ndarray, np.ndarray]:
        """Buffers for d(loss)/d(action means) (n, n_act) and d(loss)/d(values) (n,)."""
        d_mu = np.empty((n, self.actor.layers[-1][0].shape[0]), np.float32)
        d_value = np.empty(n, np.float32)
        return (d_mu, d_value), d_mu, d_value

    def backward(self, dy: Any, cache: Any) -> None:
        """Gradients of both nets from ``output_grads``' buffers and ``forward``'s cache."""
        d_mu, d_value = dy
        self.actor.backward(d_mu, cache[0])
        self.critic.backward(d_value[:, None], cache[1])


class StackedNets:
    """Actor and critic of the same shape (incl. a 1-d action) as one stack of two MLPs.

    Layer ``i`` of both nets is one ``(2, out, in)`` weight array (actor first), so every
    matrix product of the pair is one batched ``np.matmul`` call: half the numpy calls
    of :class:`PairNets`, the same arithmetic (each product is still its own GEMM).
    """

    def __init__(
        self,
        layers: list[tuple[np.ndarray, np.ndarray]],
        grads: list[tuple[np.ndarray, np.ndarray]],
    ):
        self.layers = layers
        self.grads = grads

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
        """(action means (B, 1), values (B,), the activations (B, width) of both nets per layer)."""
        acts = [x]
        h = x  # (B, in), broadcast against both nets' first layer
        for W, b in self.layers[:-1]:
            h = np.matmul(h, W.transpose(0, 2, 1))
            h += b[:, None, :]
            np.tanh(h, out=h)
            acts.append(h)
        W, b = self.layers[-1]
        out = np.matmul(h, W.transpose(0, 2, 1))
        out += b[:, None, :]
        return out[0], out[1, :, 0], acts

    def output_grads(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A (2, n, 1) buffer for d(loss)/d(outputs) and its actor (n, 1) and critic (n,) views."""
        dy = np.empty((2, n, 1), np.float32)
        return dy, dy[0], dy[1, :, 0]

    def backward(self, dy: np.ndarray, acts: Any) -> None:
        """Gradients of both nets from d(loss)/d(outputs) ``dy`` (2, B, 1) and ``forward``'s activations."""
        for i in range(len(self.layers) - 1, -1, -1):
            W, _ = self.layers[i]
            gW, gb = self.grads[i]
            a = acts[i]
            np.matmul(dy.transpose(0, 2, 1), a, out=gW)
            kernels.sum_rows(dy, gb)
            if i:
                dy = np.matmul(dy, W)
                kernels.tanh_backward(dy, a)
