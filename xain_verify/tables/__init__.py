"""The paper's tables as library results: Tables I-II (crowd navigation), III (warehouse).

Each takes minutes (every policy on every held-out world)::

    from xain_verify.tables import crowdnav_tables
    table = crowdnav_tables({"M-VIPER": "trees/crowdnav/mviper.json"}, episodes=50)
    print(table.to_markdown())
    table.data["rows"][0]["pooled"]["success_pct"]

``xain-verify table`` is this, plus writing ``table.md``, ``table.json`` and the
figures (:meth:`Table.save`). Evaluating policies on worlds without a table:
:func:`evaluate_worlds` and :func:`pooled`.
"""

from ._run import evaluate_worlds, evaluation_document, plot_evaluation, pooled, worlds_of
from ._tables import (
    EVAL_SEED,
    WAREHOUSE_EVAL_SEED,
    Table,
    blocking_counts,
    crowdnav_tables,
    warehouse_table,
)

__all__ = [
    "EVAL_SEED",
    "WAREHOUSE_EVAL_SEED",
    "Table",
    "blocking_counts",
    "crowdnav_tables",
    "evaluate_worlds",
    "evaluation_document",
    "plot_evaluation",
    "pooled",
    "warehouse_table",
    "worlds_of",
]
