"""The tree model: policy schemas, the tree-policy artifact and its conversions."""

from .._float32 import floor_array as float32_floor
from .._lazy import lazy_attributes
from ._edit import Change, Split, edit, node_origins
from ._schema import (
    Action,
    Feature,
    Grid,
    Schema,
    available_schemas,
    load_schema,
    registered_schema,
)
from ._tree import LeafBoxes, TreePolicy

# Conversions and exports load on first use: `xain-verify check` never needs them.
_LAZY = {
    "TreeView": "._export",
    "export_dot": "._export",
    "export_svg": "._export",
    "export_text": "._export",
    "tree_view": "._export",
    "from_sklearn": "._sklearn",
    "load_sklearn_model": "._sklearn",
    "to_sklearn": "._sklearn",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = [
    "Action",
    "Change",
    "Feature",
    "Grid",
    "LeafBoxes",
    "Schema",
    "Split",
    "TreePolicy",
    "TreeView",
    "available_schemas",
    "edit",
    "export_dot",
    "export_svg",
    "export_text",
    "float32_floor",
    "from_sklearn",
    "load_schema",
    "load_sklearn_model",
    "node_origins",
    "registered_schema",
    "to_sklearn",
    "tree_view",
]
