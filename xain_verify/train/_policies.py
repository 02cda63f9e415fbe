"""Policies by file: a tree ``.json``, an expert ``.zip`` or the world's ``baseline``.

Here, above :mod:`xain_verify.sim`, because an expert file is this package's
format; a tree is :mod:`xain_verify.model`'s and a baseline the env's own.
torch loads only for an expert.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import InputError
from ..execute import Load, file_data, loader, materialize, relocated
from ..sim.evaluate import Policy, check_policy
from ._expert import MAX_EXPERT_BYTES

__all__ = ["load_policy", "policy_data"]


def load_policy(spec: str | os.PathLike[str], *, env=None) -> Policy:
    """Resolve a policy argument: ``"baseline"``, a tree ``.json`` or an expert ``.zip``.

    Parameters
    ----------
    spec : str or path-like
    env : NavEnv subclass, optional
        The task the policy is to run in: ``"baseline"`` is its
        :meth:`~xain_verify.sim._core.NavEnv.baseline` (required for it), and
        a tree or expert must speak its schema (:func:`check_policy`).

    Raises
    ------
    InputError
        If the file is missing or of an unknown kind, the policy does not
        speak the env's schema, or the ``train`` extra needed for experts is missing.
    """
    text = os.fspath(spec)
    if text == "baseline":
        if env is None:
            raise InputError("'baseline' needs a world to choose its controller", fix="name one")
        return env.baseline()
    path = Path(text)
    if not path.is_file():
        raise InputError(
            "no such policy file", path=path, fix="give a tree .json, an expert .zip or 'baseline'"
        )
    if path.suffix == ".json":
        from ..model import TreePolicy

        policy = TreePolicy.load(path)
    elif path.suffix == ".zip":
        try:
            import torch

            from ._expert import load_expert
        except ImportError as exc:
            raise InputError(
                f"loading an expert needs the train extra ({exc})",
                path=path,
                fix="pip install 'xain-verify[train]'",
            ) from None

        # A small MLP on a batch of a few observations gains nothing from intra-op
        # threads, and on a shared machine they contend (benchmarks/sim.py measures
        # the expert's batch time with the default threads against one).
        torch.set_num_threads(1)
        policy = load_expert(path)
    else:
        raise InputError(
            f"unknown policy file type {path.suffix!r}",
            path=path,
            fix="give a tree .json, an expert .zip or 'baseline'",
        )
    if env is not None:
        try:
            check_policy(policy, env)
        except InputError as exc:
            raise exc.located(path=path) from None
    return policy


def policy_data(policy) -> Load:
    """A loaded policy as data for the executor: what a worker rebuilds it from.

    An expert travels as its file's bytes, read on the worker by
    :func:`load_policy` (its caps included); a tree or a world's baseline as
    :func:`xain_verify.sim.tasks.policy_data` sends them.

    Raises
    ------
    InputError
        An expert whose file changed since it was loaded.
    TypeError
        A policy of another kind (it cannot travel as data).
    """
    from .._io import sha256_hex
    from ..sim.tasks import policy_data as sim_policy_data

    path = getattr(policy, "path", None)
    if path is None or not hasattr(policy, "sha256"):
        return sim_policy_data(policy)
    data = file_data(path, kind="expert", max_bytes=MAX_EXPERT_BYTES)
    if sha256_hex(data["bytes"]) != policy.sha256:
        raise InputError("the expert file changed since it was loaded", path=path)
    return Load("train.expert", data, local=policy)


@loader("train.expert")
def _expert_from_data(data) -> Policy:
    try:
        return load_policy(materialize(data))
    except InputError as exc:
        raise relocated(exc, data) from None
