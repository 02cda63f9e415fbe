"""The before/after comparison of a repair in the world (``fix --eval``)."""

from __future__ import annotations


def compare(
    original, fixed, worlds, *, episodes: int = 100, seed: int = 0, executor=None
) -> list[dict]:
    """Run ``original`` and ``fixed`` on the same seeds in each world; one dict per world.

    Parameters
    ----------
    original, fixed : TreePolicy
    worlds : list of Scenario
        Loaded scenarios (:func:`xain_verify.sim.load_scenario`).
    episodes : int, default=100
    seed : int, default=0
        Episode ``k`` uses seed ``seed + k``, for both trees.
    executor : Executor, optional
        Where the episodes run (:mod:`xain_verify.execute`; default this
        process); the results do not depend on it.

    Returns
    -------
    list of dict
        ``scenario``, ``heldout``, ``episodes``, ``seed``, the Table-I
        summaries ``original`` and ``fixed``, and ``worse``: sentences naming
        a crash rate that rose or a success rate that fell.
    """
    from ..sim.tasks import evaluate_all

    results = evaluate_all(
        {"original": original, "fixed": fixed},
        worlds,
        episodes=episodes,
        seed=seed,
        executor=executor,
    )
    out = []
    for scenario in worlds:
        a, b = (results[scenario.name][k].summary for k in ("original", "fixed"))
        worse = []
        if b["crash_pct"] > a["crash_pct"]:
            worse.append(f"crash rate rose from {a['crash_pct']:.0f}% to {b['crash_pct']:.0f}%")
        if b["success_pct"] < a["success_pct"]:
            worse.append(f"success fell from {a['success_pct']:.0f}% to {b['success_pct']:.0f}%")
        out.append(
            {
                "scenario": scenario.name,
                "heldout": scenario.heldout,
                "episodes": episodes,
                "seed": seed,
                "original": a,
                "fixed": b,
                "worse": worse,
            }
        )
    return out
