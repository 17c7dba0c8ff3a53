"""The deterministic actor of a trained policy, compiled: the same digits on
every x86-64 CPU.

Torch and its BLAS choose kernels per CPU and per batch size (AVX2 or
AVX-512, blocked sums in different orders), so ``predict()``'s float32
actions differ in the last bits between machines, and a benchmark row
flown by an agent with them.  :class:`CompiledActor` computes the same
function in float64 with a plain Numba kernel: every sum runs over its
inputs in index order, no fused multiply-add, no ``fastmath``, no BLAS,
so each number is the same IEEE operations in the same order on any
CPU (as the physics kernels are; ``tanh`` and ``exp`` are libm's, as the
physics' ``sin`` and ``cos``).  A handwritten forward pass rather than a
library because no maintained one promises a fixed summation order.

It also applies the ``VecNormalize`` observation normalisation (in
float64, where ``predict()``'s callers round the normalised observation
to float32) and the action space's bounds, so its actions equal
``predict()``'s within float32 rounding (the test's tolerance: 1e-4 in
action units, the observed differences are below 1e-5), not bit for bit.

The path reproduced, per algorithm (Stable-Baselines3 2.x / sb3-contrib):

* PPO (``ActorCriticPolicy``): ``mlp_extractor.policy_net`` (Linear and
  Tanh/ReLU layers), ``action_net`` (the Gaussian's mean), clipped to the
  action space.  :class:`agents.asymmetric.AsymmetricActorCriticPolicy`:
  the actor reads the first ``actor_dim`` columns (``ActorSlice``); with
  ``actor_skip`` the action net reads ``[features | latent]``.
* SAC (``SACPolicy``): ``actor.latent_pi``, ``actor.mu``, ``tanh``, mapped
  from ``[-1, 1]`` to the action space (``unscale_action``).
* RecurrentPPO (``RecurrentActorCriticPolicy``): ``lstm_actor`` (gates
  ``i, f, g, o`` as torch orders them; state zeroed where an episode
  starts, as ``_process_sequence``), then as PPO.

Anything else (another features extractor or activation, gSDE, a shared
LSTM, a policy class not listed) raises :class:`UnsupportedActor`, and
:class:`agents.policy.AgentPolicy` then acts through ``predict()``.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numba import njit

__all__ = ["CompiledActor", "UnsupportedActor", "extract_actor"]

_IDENTITY, _TANH, _RELU = 0, 1, 2
_CLIP, _TANH_UNSCALE = 0, 1


class UnsupportedActor(Exception):
    """The model's actor is not one :func:`extract_actor` reproduces."""


@njit(cache=True)
def _activate(v, code):
    if code == _TANH:
        return math.tanh(v)
    if code == _RELU:
        return v if v > 0.0 else 0.0
    return v


@njit(cache=True)
def _affine(weights, w_off, b_off, n_in, n_out, x, out, rows):
    """``out[r, i] = sum_j W[i, j] x[r, j] + b[i]`` for ``r < rows``, each
    sum in ``j`` order.  ``W`` is stored transposed (``n_in`` rows of
    ``n_out``) so the inner loop runs over outputs: independent sums,
    vectorisable without reordering any of them; each weight row is read
    once for all satellites (the large layers do not fit in cache)."""
    for r in range(rows):
        for i in range(n_out):
            out[r, i] = 0.0
    for j in range(n_in):
        # Slices (not offsets into ``weights``) let LLVM vectorise the loop: ~3x.
        w = weights[w_off + j * n_out:w_off + (j + 1) * n_out]
        for r in range(rows):
            xj = x[r, j]
            o = out[r]
            for i in range(n_out):
                o[i] += w[i] * xj
    for r in range(rows):
        for i in range(n_out):
            out[r, i] += weights[b_off + i]


@njit(cache=True)
def _sigmoid(v):
    return 1.0 / (1.0 + math.exp(-v))


@njit(cache=True)
def actor_forward(obs, mean, std, clip_obs, weights, lstm, h, c, starts, layers, head, low, high, out):
    """Actions ``out (n, m)`` of ``obs (n, d)`` (float64 throughout).

    ``mean``/``std`` (length ``d``, or empty: no normalisation) normalise
    as VecNormalize does, clipped to ``+-clip_obs``.  ``lstm`` rows
    ``(n_in, hidden, w_ih, w_hh, b_ih, b_hh)`` (offsets into ``weights``)
    are LSTM layers run first, their states ``h``/``c`` ``(layers, n,
    hidden)`` updated in place, zeroed first where ``starts``.  ``layers``
    rows ``(n_in, n_out, w, b, activation, skip)``: affine maps, ``skip``
    = the input is ``[features | previous output]``.  ``head``: clip to
    ``[low, high]``, or tanh then map ``[-1, 1]`` onto it; then ``[-1, 1]``.
    """
    n, d = obs.shape
    width = d
    for k in range(lstm.shape[0]):
        width = max(width, 4 * lstm[k, 1])
    for k in range(layers.shape[0]):
        width = max(width, layers[k, 0], layers[k, 1])
    feat = np.empty((n, width))
    a = np.empty((n, width))
    b = np.empty((n, width))
    g1 = np.empty((n, width))
    g2 = np.empty((n, width))
    normalise = mean.shape[0] > 0
    for r in range(n):
        for k in range(d):
            v = obs[r, k]
            if normalise:
                v = (v - mean[k]) / std[k]
                v = min(max(v, -clip_obs), clip_obs)
            feat[r, k] = v
    nf = d
    for k in range(lstm.shape[0]):
        n_in, hid = lstm[k, 0], lstm[k, 1]
        for r in range(n):
            if starts[r]:
                for i in range(hid):
                    h[k, r, i] = 0.0
                    c[k, r, i] = 0.0
            for i in range(hid):
                a[r, i] = h[k, r, i]
        _affine(weights, lstm[k, 2], lstm[k, 4], n_in, 4 * hid, feat, g1, n)
        _affine(weights, lstm[k, 3], lstm[k, 5], hid, 4 * hid, a, g2, n)
        for r in range(n):
            for i in range(hid):
                gi = _sigmoid(g1[r, i] + g2[r, i])
                gf = _sigmoid(g1[r, hid + i] + g2[r, hid + i])
                gg = math.tanh(g1[r, 2 * hid + i] + g2[r, 2 * hid + i])
                go = _sigmoid(g1[r, 3 * hid + i] + g2[r, 3 * hid + i])
                ci = gf * c[k, r, i] + gi * gg
                c[k, r, i] = ci
                h[k, r, i] = go * math.tanh(ci)
            for i in range(hid):
                feat[r, i] = h[k, r, i]
        nf = hid
    for r in range(n):
        for i in range(nf):
            a[r, i] = feat[r, i]
    for k in range(layers.shape[0]):
        n_in, n_out = layers[k, 0], layers[k, 1]
        if layers[k, 5]:
            # [features | latent]: the latent moves up behind the features.
            for r in range(n):
                for i in range(n_in - nf - 1, -1, -1):
                    a[r, nf + i] = a[r, i]
                for i in range(nf):
                    a[r, i] = feat[r, i]
        _affine(weights, layers[k, 2], layers[k, 3], n_in, n_out, a, b, n)
        for r in range(n):
            for i in range(n_out):
                a[r, i] = _activate(b[r, i], layers[k, 4])
    for r in range(n):
        for i in range(out.shape[1]):
            v = a[r, i]
            if head == _TANH_UNSCALE:
                v = low[i] + 0.5 * (math.tanh(v) + 1.0) * (high[i] - low[i])
            else:
                v = min(max(v, low[i]), high[i])
            out[r, i] = min(max(v, -1.0), 1.0)


def _activation_code(module) -> int:
    from torch import nn

    if type(module) is nn.Tanh:
        return _TANH
    if type(module) is nn.ReLU:
        return _RELU
    raise UnsupportedActor(f"activation {type(module).__name__} is not reproduced")


class CompiledActor:
    """``act(obs, episode_start)`` -> deterministic actions ``(n, act_dim)``,
    float64, in ``[-1, 1]``: the policy's mean action (see the module
    docstring), from raw observations when given the normalisation
    statistics (``obs_mean``, ``obs_std = sqrt(var + epsilon)``,
    ``clip_obs``), else from normalised ones.

    The weights are copied (as float64) from the torch modules when made
    and at every :meth:`reset`, so a reset sees weights changed since.
    A recurrent actor keeps its LSTM state ``(layers, n, hidden)`` here;
    :meth:`reset` clears it.
    """

    def __init__(self, policy, kind: str, columns: Optional[int], obs_mean=None, obs_std=None,
                 clip_obs: float = np.inf):
        self.policy = policy
        self.kind = kind
        self.columns = columns  # an ActorSlice's: the actor reads the first ``columns``
        space = policy.action_space
        self._low = np.asarray(space.low, dtype=np.float64)
        self._high = np.asarray(space.high, dtype=np.float64)
        self._mean = np.zeros(0) if obs_mean is None else np.ascontiguousarray(obs_mean, dtype=np.float64)
        self._std = np.zeros(0) if obs_std is None else np.ascontiguousarray(obs_std, dtype=np.float64)
        self._clip = float(clip_obs)
        self._modules()  # raises UnsupportedActor before anything is kept
        self.reset()

    @property
    def recurrent(self) -> bool:
        return self.kind == "recurrent"

    def _modules(self):
        """``(lstm, [(linear, activation code, skip)], head)`` of the actor."""
        from torch import nn

        policy = self.policy
        if self.kind == "sac":
            seq, last, head = policy.actor.latent_pi, policy.actor.mu, _TANH_UNSCALE
        else:
            seq, last, head = policy.mlp_extractor.policy_net, policy.action_net, _CLIP
        mods = list(seq)
        layers = []
        for i, m in enumerate(mods):
            if type(m) is nn.Linear:
                follow = mods[i + 1] if i + 1 < len(mods) else None
                code = _IDENTITY if follow is None or type(follow) is nn.Linear else _activation_code(follow)
                layers.append((m, code, False))
            elif i == 0 or type(mods[i - 1]) is not nn.Linear:
                raise UnsupportedActor(f"layer {type(m).__name__} is not reproduced")
        if type(last) is not nn.Linear:
            raise UnsupportedActor(f"action layer {type(last).__name__} is not reproduced")
        layers.append((last, _IDENTITY, bool(getattr(policy.mlp_extractor, "actor_skip", False))
                       if self.kind != "sac" else False))
        lstm = None
        if self.kind == "recurrent":
            lstm = policy.lstm_actor
            if not lstm.bias or lstm.batch_first or lstm.bidirectional or lstm.proj_size:
                raise UnsupportedActor("only a plain LSTM (bias, one direction, no projection) is reproduced")
        return lstm, layers, head

    def refresh(self) -> None:
        """Copy the weights from the torch modules (float32 -> float64, exact)."""
        lstm, layers, self._head = self._modules()
        chunks, offset = [], 0

        def put(tensor, transpose=False):
            nonlocal offset
            a = tensor.detach().cpu().double().numpy()
            a = np.ascontiguousarray(a.T if transpose else a).ravel()
            chunks.append(a)
            offset += a.size
            return offset - a.size

        rows = []
        if lstm is not None:
            for k in range(lstm.num_layers):
                w_ih = put(getattr(lstm, f"weight_ih_l{k}"), True)
                w_hh = put(getattr(lstm, f"weight_hh_l{k}"), True)
                b_ih = put(getattr(lstm, f"bias_ih_l{k}"))
                b_hh = put(getattr(lstm, f"bias_hh_l{k}"))
                rows.append((lstm.input_size if k == 0 else lstm.hidden_size, lstm.hidden_size,
                             w_ih, w_hh, b_ih, b_hh))
        self._lstm = np.array(rows, dtype=np.int64).reshape(len(rows), 6)
        table = []
        for linear, code, skip in layers:
            w = put(linear.weight, True)
            b = put(linear.bias) if linear.bias is not None else None
            if b is None:
                raise UnsupportedActor("a linear layer without bias is not reproduced")
            table.append((linear.in_features, linear.out_features, w, b, code, int(skip)))
        self._layers = np.array(table, dtype=np.int64)
        self._weights = np.concatenate(chunks)
        self._hidden = (lstm.num_layers, lstm.hidden_size) if lstm is not None else (0, 0)

    def reset(self) -> None:
        self.refresh()
        self.state = None

    def act(self, obs: np.ndarray, episode_start: Optional[np.ndarray] = None) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        if self.columns is not None:
            x = x[:, :self.columns]
        x = np.ascontiguousarray(x)
        n = len(x)
        if self.state is None or self.state[0].shape[1] != n:
            self.state = (np.zeros((self._hidden[0], n, self._hidden[1])),
                          np.zeros((self._hidden[0], n, self._hidden[1])))
        starts = np.zeros(n, dtype=np.bool_) if episode_start is None else \
            np.ascontiguousarray(episode_start, dtype=np.bool_)
        out = np.empty((n, len(self._low)))
        actor_forward(x, self._mean, self._std, self._clip, self._weights, self._lstm, self.state[0],
                      self.state[1], starts, self._layers, self._head, self._low, self._high, out)
        return out


def extract_actor(model, obs_mean=None, obs_std=None, clip_obs: float = np.inf) -> CompiledActor:
    """The compiled deterministic actor of an SB3 PPO, SAC or RecurrentPPO
    ``model`` (an algorithm, a :class:`agents.artifacts.LoadedModel` or a
    policy; see the module docstring); raises :class:`UnsupportedActor`."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.sac.policies import SACPolicy

    policy = getattr(model, "policy", model)
    space = policy.action_space
    if getattr(space, "low", None) is None:
        raise UnsupportedActor(f"action space {space} is not a Box")
    if getattr(policy, "use_sde", False):
        raise UnsupportedActor("gSDE policies are not reproduced")
    if isinstance(policy, SACPolicy):
        kind, extractor = "sac", policy.actor.features_extractor
    elif isinstance(policy, ActorCriticPolicy):
        kind, extractor = "mlp", policy.pi_features_extractor
        if getattr(policy, "squash_output", False):
            raise UnsupportedActor("squashed on-policy actors are not reproduced")
        if hasattr(policy, "lstm_actor"):
            if getattr(policy, "shared_lstm", False):
                raise UnsupportedActor("a shared LSTM is not reproduced")
            kind = "recurrent"
    else:
        raise UnsupportedActor(f"policy {type(policy).__name__} is not reproduced")
    from .asymmetric import ActorSlice

    columns = None
    if type(extractor) is ActorSlice:
        columns = extractor.actor_dim
    elif type(extractor) is not FlattenExtractor:
        raise UnsupportedActor(f"features extractor {type(extractor).__name__} is not reproduced")
    return CompiledActor(policy, kind, columns, obs_mean, obs_std, clip_obs)
