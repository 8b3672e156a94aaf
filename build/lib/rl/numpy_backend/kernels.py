"""Compiled (numba) kernels of the numpy backend: the elementwise parts of a PPO step.

Why numba here: on this task a minibatch is 64 samples and the networks are
64 wide, so after the matrix products (numpy/BLAS, at the core's arithmetic
speed) what is left is some forty tiny elementwise numpy calls per minibatch
(the clipped-surrogate loss and its gradient, the value loss, the logged
statistics) and a dozen passes of Adam over the ~9k parameters, each call
paying numpy's per-call overhead. Each kernel below does one of those groups
in a single compiled loop. The update's matrix products and ``tanh`` stay in
numpy: numpy's ``tanh`` is vectorized, numba's is a scalar libm call per
element. The rollout's forward pass (:func:`act`: four rows per call, where
numpy's per-call overhead dominates) is compiled whole.

The arithmetic is torch's, in float32 per sample as torch does it (sums are
accumulated in float64, which only removes rounding), and
``tests/rl/test_numpy_ppo.py`` checks the resulting update against stock SB3.
``error_model="numpy"`` lets the loops vectorize (no Python division checks);
``cache=True`` compiles once per machine into ``__pycache__`` (a few seconds)
and loads in milliseconds afterwards.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)

_jit = numba.njit(cache=True, error_model="numpy", nogil=True)


@_jit
def surrogate_loss(
    mu,
    value,
    actions,
    advantages,
    returns,
    old_log_prob,
    log_std,
    clip_range,
    ent_coef,
    vf_coef,
    normalize_advantage,
    d_mu,
    d_value,
    g_log_std,
    stats,
):
    """PPO's clipped-surrogate loss, value loss and entropy bonus, and their gradients.

    Writes d(loss)/d(mu) into ``d_mu`` (B, n_act), d(loss)/d(value) into ``d_value`` (B,)
    and d(loss)/d(log_std) into ``g_log_std``; ``stats`` gets (pg loss, value loss,
    entropy loss, loss, approx kl, clip fraction) as SB3 logs them.
    """
    n, n_act = mu.shape
    f32 = np.float32
    # advantage normalization with torch's unbiased std
    mean = 0.0
    for r in range(n):
        mean += advantages[r]
    mean = f32(mean / n)
    scale = f32(1.0)
    if normalize_advantage and n > 1:
        ss = 0.0
        for r in range(n):
            d = advantages[r] - mean
            ss += d * d
        scale = f32(math.sqrt(ss / (n - 1))) + f32(1e-8)
    else:
        mean = f32(0.0)
    inv_std = np.empty(n_act, np.float32)
    log_norm = f32(0.0)  # sum over action dims of (log_std + log sqrt(2 pi))
    for j in range(n_act):
        inv_std[j] = np.exp(-log_std[j])
        log_norm += log_std[j] + f32(_LOG_SQRT_2PI)
        g_log_std[j] = f32(0.0)
    lo, hi = f32(1.0 - clip_range), f32(1.0 + clip_range)
    clip32 = f32(clip_range)
    k_pg = f32(-1.0 / n)
    k_v = f32(2.0 * vf_coef / n)
    pg = 0.0
    vl = 0.0
    kl = 0.0
    clipped = 0
    for r in range(n):
        adv = (advantages[r] - mean) / scale if normalize_advantage and n > 1 else advantages[r]
        zz = f32(0.0)
        for j in range(n_act):
            z = (actions[r, j] - mu[r, j]) * inv_std[j]
            zz += z * z
        log_prob = f32(-0.5) * zz - log_norm
        log_ratio = log_prob - old_log_prob[r]
        ratio = np.exp(log_ratio)
        surr1 = adv * ratio
        surr2 = adv * min(max(ratio, lo), hi)
        pg += min(surr1, surr2)
        r1 = ratio - f32(1.0)
        kl += r1 - log_ratio
        if abs(r1) > clip32:
            clipped += 1
        v_err = value[r] - returns[r]
        vl += v_err * v_err
        d_value[r] = k_v * v_err
        # d loss / d ratio flows through the unclipped term where it is the smaller one (ties:
        # torch's min() gives each half and clamp passes its half on, so the full gradient)
        d_lp = surr1 * k_pg if surr1 <= surr2 else f32(0.0)
        for j in range(n_act):
            z = (actions[r, j] - mu[r, j]) * inv_std[j]
            d_mu[r, j] = d_lp * z * inv_std[j]
            g_log_std[j] += d_lp * (z * z - f32(1.0))
    entropy_loss = 0.0
    for j in range(n_act):
        g_log_std[j] -= f32(ent_coef)
        entropy_loss -= 0.5 + _LOG_SQRT_2PI + log_std[j]
    pg_loss = -pg / n
    value_loss = vl / n
    stats[0] = pg_loss
    stats[1] = value_loss
    stats[2] = entropy_loss
    stats[3] = pg_loss + ent_coef * entropy_loss + vf_coef * value_loss
    stats[4] = kl / n
    stats[5] = clipped / n


@_jit
def clip_and_adam(flat, grad, m, v, step, max_grad_norm, lr, beta1, beta2, eps):
    """Joint gradient-norm clipping, then torch.optim.Adam's step (single-tensor path), in place.

    torch: ``m.lerp_(g, 1 - b1); v.mul_(b2).addcmul_(g, g, 1 - b2);
    p.addcdiv_(m, sqrt(v) / sqrt(1 - b2^t) + eps, value=-lr / (1 - b1^t))``.
    """
    f32 = np.float32
    ss = 0.0
    for q in range(grad.shape[0]):
        ss += grad[q] * grad[q]
    coef = max_grad_norm / (math.sqrt(ss) + 1e-6)
    c = f32(coef) if coef < 1.0 else f32(1.0)
    ob1, fb2, ob2 = f32(1.0 - beta1), f32(beta2), f32(1.0 - beta2)
    bc2 = f32(math.sqrt(1.0 - beta2**step))
    step_size = f32(lr / (1.0 - beta1**step))
    fe = f32(eps)
    for q in range(grad.shape[0]):
        g = grad[q] * c
        grad[q] = g
        mq = m[q] + (g - m[q]) * ob1
        vq = v[q] * fb2 + ob2 * g * g
        m[q] = mq
        v[q] = vq
        flat[q] -= step_size * mq / (np.sqrt(vq) / bc2 + fe)


@_jit
def _mlp(x, flat, table):
    """A tanh MLP (identity output layer) on a handful of rows, weights in place.

    Layer ``i`` has its weight (out, in), torch's layout, at ``flat[table[i, 0]:]`` and its
    bias at ``flat[table[i, 1]:]``, with ``table[i, 2:4] = (in, out)``.

    The products are BLAS's (``np.dot``), not loops the compiler may reassociate: with
    ``fastmath`` reassociation, the kernel compiled in a process and the same kernel loaded
    from numba's cache summed in different orders, so a fresh clone's first trial differed
    from every later run of the same request.
    """
    h = x
    last = table.shape[0] - 1
    for i in range(table.shape[0]):
        n_in, n_out = table[i, 2], table[i, 3]
        W = flat[table[i, 0] : table[i, 0] + n_out * n_in].reshape((n_out, n_in))
        b = flat[table[i, 1] : table[i, 1] + n_out]
        out = np.dot(h, W.T)
        for r in range(h.shape[0]):
            for j in range(n_out):
                acc = out[r, j] + b[j]
                # tanh as 1 - 2 / (exp(2x) + 1) in double precision: the float32 result is
                # as accurate as tanhf's, and numba's tanhf is slower than its exp
                out[r, j] = (
                    np.float32(1.0 - 2.0 / (math.exp(2.0 * np.float64(acc)) + 1.0))
                    if i < last
                    else acc
                )
        h = out
    return h


@_jit
def act(x, flat, actor_table, critic_table, log_std, noise):
    """Rollout forward pass: actions = mean + std * noise, values (B, 1), log-probabilities (B,)."""
    mu = _mlp(x, flat, actor_table)
    values = _mlp(x, flat, critic_table)
    n, n_act = mu.shape
    log_norm = np.float32(0.0)
    for j in range(n_act):
        log_norm += log_std[j] + np.float32(_LOG_SQRT_2PI)
    log_prob = np.empty(n, np.float32)
    for r in range(n):
        s = np.float32(0.0)
        for j in range(n_act):
            e = noise[r, j]
            mu[r, j] += np.exp(log_std[j]) * e
            s += e * e
        log_prob[r] = np.float32(-0.5) * s - log_norm
    return mu, values, log_prob


@_jit
def tanh_backward(d, a):
    """``d *= 1 - a * a`` in place (the gradient through ``a = tanh(x)``), any shape."""
    df = d.reshape(-1)
    af = a.reshape(-1)
    one = np.float32(1.0)
    for q in range(df.shape[0]):
        df[q] *= one - af[q] * af[q]


@_jit
def sum_rows(d, out):
    """``out = d.sum(axis=-2)`` for ``d`` of shape (..., rows, cols) flattened to (m, rows, cols)."""
    for i in range(d.shape[0]):
        for j in range(d.shape[2]):
            out[i, j] = np.float32(0.0)
        for r in range(d.shape[1]):
            for j in range(d.shape[2]):
                out[i, j] += d[i, r, j]
