"""The expert file: a zip of a JSON description and a weights-only state dict.

No pickle is read: ``expert.json`` says how to rebuild the policy network
(architecture, observation bounds, action count), and ``policy.pt`` holds its
tensors, loaded with ``torch.load(..., weights_only=True)``.
"""

from __future__ import annotations

import functools
import io
import itertools
import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes, parse_json, read_input, sha256_hex
from .._limits import (
    MAX_ACTIONS,
    MAX_EXPERT_BYTES,
    MAX_LAYER_UNITS,
    MAX_LAYERS,
    MAX_NETWORK_PARAMETERS,
    MAX_OBSERVATION_SIZE,
    MAX_ZIP_MEMBER_BYTES,
    MAX_ZIP_MEMBERS,
)
from ..exceptions import InputError
from ._registry import check_env_record

__all__ = ["EXPERT_FORMAT", "EXPERT_FORMAT_VERSION", "Expert", "load_expert", "save_expert"]

EXPERT_FORMAT = "xain-expert"
EXPERT_FORMAT_VERSION = 1
#: Larger files are refused before they are opened.
#: Observation bounds beyond this magnitude count as unbounded (gymnasium uses float32 max).
_UNBOUNDED = 1e6

_META = "expert.json"
_WEIGHTS = "policy.pt"
_OPTIMIZER = "optimizer.pt"


def _activation(name: str):
    import torch.nn as nn

    return {"tanh": nn.Tanh, "relu": nn.ReLU}[name]


@functools.cache
def _extractor_class():
    import torch as th
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class ScaledFlatten(BaseFeaturesExtractor):
        """Flatten and map bounded features to [-1, 1]; unbounded ones pass through.

        The crowdnav state mixes metres (0..20), radians, an action index and
        binary cells; a fixed affine map keeps the first layer well conditioned
        without a running normaliser whose statistics would have to be saved.
        """

        def __init__(self, observation_space):
            n = int(np.prod(observation_space.shape))
            super().__init__(observation_space, features_dim=n)
            low = np.asarray(observation_space.low, dtype=np.float64).reshape(-1)
            high = np.asarray(observation_space.high, dtype=np.float64).reshape(-1)
            bounded = (np.abs(low) < _UNBOUNDED) & (np.abs(high) < _UNBOUNDED) & (high > low)
            low, high = np.where(bounded, low, -1.0), np.where(bounded, high, 1.0)
            center, scale = (high + low) / 2, (high - low) / 2
            self.register_buffer("center", th.as_tensor(center, dtype=th.float32))
            self.register_buffer("scale", th.as_tensor(scale, dtype=th.float32))

        def forward(self, observations):
            return (observations.flatten(1) - self.center) / self.scale

    return ScaledFlatten


def policy_kwargs(*, net_arch: list[int], activation: str, scale_observations: bool) -> dict:
    """stable-baselines3 ``policy_kwargs`` for the architecture an expert file records."""
    kwargs = {
        "net_arch": {"pi": list(net_arch), "vf": list(net_arch)},
        "activation_fn": _activation(activation),
    }
    if scale_observations:
        kwargs["features_extractor_class"] = _extractor_class()
    return kwargs


def _bounds_to_json(values) -> list:
    return [None if not np.isfinite(v) or abs(v) >= _UNBOUNDED else float(v) for v in values]


def _bounds_from_json(values, sign: float) -> np.ndarray:
    return np.array([sign * np.inf if v is None else float(v) for v in values], dtype=np.float32)


def save_expert(
    path: str | os.PathLike[str],
    *,
    policy,
    meta: dict,
    optimizer=None,
    extra: dict | None = None,
) -> str:
    """Write an expert (or checkpoint) file atomically; return its ``sha256:`` hash.

    Parameters
    ----------
    path : path-like
        The ``.zip`` to write.
    policy : stable_baselines3 ActorCriticPolicy
        Its ``state_dict`` is saved.
    meta : dict
        Plain JSON: ``architecture``, ``env``, ``schema``, ``provenance``.
        Observation bounds and the action count are added from the policy.
    optimizer : torch.optim.Optimizer, optional
        Saved too (weights only) so that training can resume.
    extra : dict, optional
        More JSON members (``trainer.json`` for checkpoints).
    """
    import torch as th

    space = policy.observation_space
    doc = {
        "format": EXPERT_FORMAT,
        "format_version": EXPERT_FORMAT_VERSION,
        **meta,
        "observation": {
            "shape": list(space.shape),
            "low": _bounds_to_json(np.asarray(space.low).reshape(-1)),
            "high": _bounds_to_json(np.asarray(space.high).reshape(-1)),
        },
        "n_actions": int(policy.action_space.n),
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(_META, json.dumps(doc, indent=1, sort_keys=True, allow_nan=False))
        weights = io.BytesIO()
        th.save(policy.state_dict(), weights)
        zf.writestr(_WEIGHTS, weights.getvalue())
        if optimizer is not None:
            opt = io.BytesIO()
            th.save(optimizer.state_dict(), opt)
            zf.writestr(_OPTIMIZER, opt.getvalue())
        for name, value in (extra or {}).items():
            zf.writestr(name, json.dumps(value, indent=1, sort_keys=True, allow_nan=False))
    data = buf.getvalue()
    atomic_write_bytes(path, data)
    return sha256_hex(data)


class Expert:
    """A PPO expert rebuilt from an expert file, for batch inference.

    Use :func:`load_expert` to make one.

    Attributes
    ----------
    path : Path
    sha256 : str
        ``sha256:`` hash of the file's bytes (what tree provenance records).
    meta : dict
        The parsed ``expert.json``.
    n_actions : int
    policy : stable_baselines3 ActorCriticPolicy
    """

    def __init__(self, *, path: Path, sha256: str, meta: dict, policy, members: dict) -> None:
        self.path = path
        self.sha256 = sha256
        self.meta = meta
        self.policy = policy
        self.n_actions = int(meta["n_actions"])
        self._members = members

    @property
    def schema(self) -> str | None:
        """Name of the policy schema the observations follow, if any."""
        schema = self.meta.get("schema")
        return schema.get("name") if isinstance(schema, dict) else None

    @property
    def env(self) -> dict:
        """``{"id", "import", "kwargs", "stage_key", "stages"}`` the expert was trained on."""
        return self.meta.get("env", {})

    def _obs(self, obs):
        import torch as th

        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim == 1:
            obs = obs[None, :]
        return th.as_tensor(obs)

    def log_probs(self, obs) -> np.ndarray:
        """``log pi(a | s)`` for every action: an array of shape (n, n_actions)."""
        import torch as th

        with th.no_grad():
            dist = self.policy.get_distribution(self._obs(obs)).distribution
            return th.log_softmax(dist.logits, dim=-1).numpy().astype(np.float64)

    def predict(self, obs) -> np.ndarray:
        """Deterministic (argmax) action for every state of a batch (n, n_features)."""
        import torch as th

        with th.no_grad():
            logits = self.policy.get_distribution(self._obs(obs)).distribution.logits
            return logits.argmax(dim=-1).numpy().astype(np.int64)

    __call__ = predict

    def member(self, name: str):
        """A JSON member of the file other than ``expert.json`` (``None`` if absent)."""
        return self._members.get(name)

    def __repr__(self) -> str:
        return f"Expert({str(self.path)!r}, n_actions={self.n_actions}, schema={self.schema!r})"


def load_expert(path: str | os.PathLike[str], *, with_optimizer: bool = False) -> Expert:
    """Read an expert file safely (no pickle) and rebuild its policy.

    Parameters
    ----------
    path : path-like
        An expert ``.zip`` written by ``xain-verify train``.
    with_optimizer : bool
        Also load the optimizer state of a checkpoint (``expert.optimizer_state``).

    Returns
    -------
    Expert
        With ``predict(obs_batch) -> actions`` (argmax) and ``log_probs``.

    Raises
    ------
    InputError
        If the file is missing, not an expert file, or its weights do not fit
        the architecture it describes. The message names the file.
    """
    path = Path(path)
    try:
        return _load(path, with_optimizer)
    except InputError as exc:
        raise exc.located(path=path) from None


def _read_member(zf: zipfile.ZipFile, name: str) -> bytes:
    """A member's bytes; its declared size is checked first (zipfile stops at it)."""
    info = zf.getinfo(name)
    if info.file_size > MAX_ZIP_MEMBER_BYTES:
        raise InputError(
            f"member is {info.file_size / 2**20:.0f} MiB decompressed, over the "
            f"{MAX_ZIP_MEMBER_BYTES // 2**20} MiB limit",
            where=name,
        )
    try:
        return zf.read(name)
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError, RuntimeError) as exc:
        raise InputError(f"unreadable member ({exc})", where=name) from None


def _json_member(zf: zipfile.ZipFile, name: str):
    try:
        return parse_json(_read_member(zf, name))
    except InputError as exc:
        where = f"{name}:{exc.where}" if exc.where and exc.where != name else name
        raise InputError(exc.problem, where=where, fix=exc.fix) from None


def _architecture(meta: dict) -> tuple[tuple, np.ndarray, np.ndarray, int, dict]:
    """Shape, bounds, action count and policy kwargs from ``expert.json``, checked against the caps."""
    where = _META

    def fail(key: str, problem: str):
        return InputError(problem, where=f"{where}:{key}")

    arch, obs = meta.get("architecture"), meta.get("observation")
    if not isinstance(arch, dict) or not isinstance(obs, dict):
        raise fail("architecture", "missing architecture or observation description")
    net_arch = arch.get("net_arch")
    if not (
        isinstance(net_arch, list)
        and 0 < len(net_arch) <= MAX_LAYERS
        and all(type(n) is int and 0 < n <= MAX_LAYER_UNITS for n in net_arch)
    ):
        raise fail(
            "architecture.net_arch",
            f"expected 1 to {MAX_LAYERS} layer sizes from 1 to {MAX_LAYER_UNITS}",
        )
    if arch.get("activation") not in ("tanh", "relu"):
        raise fail("architecture.activation", "expected 'tanh' or 'relu'")
    if type(arch.get("scale_observations")) is not bool:
        raise fail("architecture.scale_observations", "expected true or false")
    shape = obs.get("shape")
    if (
        not (
            isinstance(shape, list)
            and 0 < len(shape) <= 4
            and all(type(n) is int and n > 0 for n in shape)
        )
        or math.prod(shape) > MAX_OBSERVATION_SIZE
    ):
        raise fail(
            "observation.shape",
            f"expected positive sizes, at most {MAX_OBSERVATION_SIZE:,} features",
        )
    n_obs = math.prod(shape)
    bounds = []
    for key, sign in (("low", -1.0), ("high", 1.0)):
        values = obs.get(key)
        if not (
            isinstance(values, list)
            and len(values) == n_obs
            and all(v is None or (type(v) in (int, float) and math.isfinite(v)) for v in values)
        ):
            raise fail(f"observation.{key}", f"expected {n_obs} finite numbers or null")
        bounds.append(_bounds_from_json(values, sign).reshape(shape))
    n_actions = meta.get("n_actions")
    if type(n_actions) is not int or not 1 <= n_actions <= MAX_ACTIONS:
        raise fail("n_actions", f"expected an integer from 1 to {MAX_ACTIONS}")
    # Policy and value networks, heads included: refuse before torch allocates.
    sizes = [n_obs, *net_arch]
    params = 2 * sum(a * b + b for a, b in itertools.pairwise(sizes))
    params += (net_arch[-1] + 1) * (n_actions + 1)
    if params > MAX_NETWORK_PARAMETERS:
        raise fail(
            "architecture.net_arch",
            f"the network has {params:,} parameters, over the limit of {MAX_NETWORK_PARAMETERS:,}",
        )
    kwargs = policy_kwargs(
        net_arch=net_arch,
        activation=arch["activation"],
        scale_observations=arch["scale_observations"],
    )
    return tuple(shape), bounds[0], bounds[1], n_actions, kwargs


def _load(path: Path, with_optimizer: bool) -> Expert:
    data = read_input(path, kind="expert", max_bytes=MAX_EXPERT_BYTES)
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        names = set(zf.namelist())
    except (zipfile.BadZipFile, ValueError, OSError, EOFError):
        raise InputError(
            "not an expert file (not a zip archive)",
            fix="pass a file written by `xain-verify train`; stable-baselines3 .zip files "
            "are not read because they contain pickles",
        ) from None
    if _META not in names or _WEIGHTS not in names:
        hint = (
            "this looks like a stable-baselines3 model.zip (pickled); it is not loaded for safety"
            if "data" in names
            else "pass a file written by `xain-verify train`"
        )
        raise InputError(f"not an expert file (no {_META} and {_WEIGHTS})", fix=hint)
    if len(names) > MAX_ZIP_MEMBERS:
        raise InputError(f"{len(names)} members, more than the {MAX_ZIP_MEMBERS} of an expert file")
    meta = _json_member(zf, _META)
    members = {
        name: _json_member(zf, name)
        for name in sorted(names - {_META, _WEIGHTS, _OPTIMIZER})
        if name.endswith(".json")
    }
    if not isinstance(meta, dict) or meta.get("format") != EXPERT_FORMAT:
        raise InputError(f"not an {EXPERT_FORMAT} file", where=f"{_META}:format")
    if (
        type(meta.get("format_version")) is not int
        or meta["format_version"] != EXPERT_FORMAT_VERSION
    ):
        raise InputError(
            f"unknown format version {json.dumps(meta.get('format_version'))[:40]}",
            where=f"{_META}:format_version",
            fix="upgrade xain-verify",
        )
    if "env" in meta:
        check_env_record(meta["env"], where=f"{_META}:env")
    shape, low, high, n_actions, kwargs = _architecture(meta)
    weights = _read_member(zf, _WEIGHTS)
    optimizer = _read_member(zf, _OPTIMIZER) if with_optimizer and _OPTIMIZER in names else None

    import torch as th
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    policy = ActorCriticPolicy(
        spaces.Box(low=low, high=high, shape=shape, dtype=np.float32),
        spaces.Discrete(n_actions),
        lr_schedule=lambda _: 0.0,
        **kwargs,
    )
    try:
        state = th.load(io.BytesIO(weights), weights_only=True, map_location="cpu")
        policy.load_state_dict(state, strict=True)
    except Exception as exc:  # torch raises many types for bad or mismatched weights
        raise InputError(
            f"weights do not load ({type(exc).__name__}: {str(exc).splitlines()[0][:160]})",
            where=_WEIGHTS,
        ) from None
    policy.set_training_mode(False)
    expert = Expert(path=path, sha256=sha256_hex(data), meta=meta, policy=policy, members=members)
    expert.optimizer_state = None
    if optimizer is not None:
        try:
            expert.optimizer_state = th.load(
                io.BytesIO(optimizer), weights_only=True, map_location="cpu"
            )
        except Exception as exc:
            raise InputError(f"optimizer state does not load ({exc!r})", where=_OPTIMIZER) from None
    return expert
