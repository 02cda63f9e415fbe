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

from ._policies import load_policies, table_command, table_files
from ._run import (
    evaluate_worlds,
    evaluation_document,
    evaluation_header,
    plot_evaluation,
    pooled,
    summary_rows,
    worlds_of,
)
from ._tables import EVAL_SEED, WAREHOUSE_EVAL_SEED, Table, crowdnav_tables, warehouse_table

__all__ = [
    "EVAL_SEED",
    "WAREHOUSE_EVAL_SEED",
    "Table",
    "crowdnav_tables",
    "evaluate_worlds",
    "evaluation_document",
    "evaluation_header",
    "load_policies",
    "plot_evaluation",
    "pooled",
    "summary_rows",
    "table_command",
    "table_files",
    "warehouse_table",
    "worlds_of",
]
