"""The policies an evaluation or a table measures: named, loaded before any episode runs.

``eval`` labels each policy by its file name (the whole argument when two share
a name); ``table`` has one row per role (expert, M-VIPER, fixed trees), each a
file with a default under ``trees/TASK/``, and records the command line that
regenerates it.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import InputError

__all__ = ["TABLE_ROWS", "load_policies", "policy_labels", "table_command", "table_files"]

#: Per task, the rows of its table: (role, row title), in order.
TABLE_ROWS = {
    "crowdnav": [
        ("expert", "Expert (PPO)"),
        ("mviper", "M-VIPER"),
        ("oscillation_fix", "M-VIPER + oscillation fix"),
        ("xain", "XAI-N (every fix)"),
    ],
    "warehouse": [
        ("expert", "Expert (PPO)"),
        ("mviper", "M-VIPER"),
        ("xain", "M-VIPER + blocking fix"),
    ],
}
#: The row of the built-in reactive controller, last when asked for.
BASELINE_ROW = "baseline (reactive)"
#: Roles with a shipped file, used when none is given.
_DEFAULT_FILES = {"expert": "expert.zip", "mviper": "mviper.json"}


def policy_labels(sources) -> list[str]:
    """A label per policy argument: its file name, or every argument whole when two
    file names coincide (``a/tree.json`` and ``b/tree.json``)."""
    names = [s if s == "baseline" else Path(s).name for s in map(os.fspath, sources)]
    return names if len(set(names)) == len(names) else [os.fspath(s) for s in sources]


def load_policies(sources, *, env, schema=None) -> dict:
    """Label (:func:`policy_labels`) -> policy, every one loaded before any is run, so that
    a bad file fails fast.

    ``schema`` (a name or file) is the schema of tree ``.json`` files made over a
    schema file that is not shipped; such a tree runs if its features and actions
    are those of ``env``'s schema.

    Raises
    ------
    InputError
        A policy file that is missing, unreadable or does not speak ``env``'s schema.
    """
    from ..train import load_policy

    return {
        label: _tree_over(s, schema, env)
        if schema and os.fspath(s).endswith(".json")
        else load_policy(s, env=env)
        for label, s in zip(policy_labels(sources), sources, strict=True)
    }


def _tree_over(path, schema, env):
    """A tree over a custom schema, if it is laid out like the env's (features and actions)."""
    from ..model import TreePolicy
    from ..sim.evaluate import check_policy

    tree = TreePolicy.load(path, schema=schema)
    try:
        check_policy(tree, env)
    except InputError as exc:
        raise exc.located(path=path) from None
    return tree


def table_files(task: str, *, baseline: bool = False, **roles) -> dict:
    """Row title -> policy file of ``task``'s table (:data:`TABLE_ROWS`), in row order.

    ``roles`` gives a file per role (``expert=``, ``mviper=``, ``oscillation_fix=``,
    ``xain=``; None or absent: no row, except the expert and M-VIPER rows, which
    default to ``trees/TASK/expert.zip`` and ``trees/TASK/mviper.json``). Roles the
    task has no row for are ignored; ``baseline`` adds the reactive controller's row.
    """
    files = {}
    for role, title in TABLE_ROWS[task]:
        path = roles.get(role)
        if path is None and role in _DEFAULT_FILES:
            path = Path("trees") / task / _DEFAULT_FILES[role]
        if path is not None:
            files[title] = path
    if baseline:
        files[BASELINE_ROW] = "baseline"
    return files


def table_command(
    task: str,
    files: dict,
    *,
    suite: str,
    episodes: int,
    seed: int,
    backend: str,
    collision: str,
    out,
) -> str:
    """The ``xain-verify table`` command line that regenerates a table of ``files``
    (:func:`table_files`), as recorded in the table."""
    roles = {title: role for role, title in TABLE_ROWS[task]}
    what = f"--suite {suite}" if task == "crowdnav" else "--task warehouse"
    return (
        f"xain-verify table {what} --episodes {episodes} --seed {seed} "
        f"--backend {backend} --collision {collision}"
        + "".join(
            f" --{roles[title].replace('_', '-')} {path}"
            for title, path in files.items()
            if title in roles
        )
        + (" --baseline" if BASELINE_ROW in files else "")
        + f" -o {out}"
    )
