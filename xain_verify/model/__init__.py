"""The tree model: policy schemas, the tree-policy artifact and its conversions."""

from .._float32 import floor_array as float32_floor
from ._export import export_dot, export_text
from ._schema import Action, Feature, Grid, Schema, available_schemas, load_schema
from ._sklearn import from_sklearn, load_sklearn_model, to_sklearn
from ._tree import LeafBoxes, TreePolicy

__all__ = [
    "Action",
    "Feature",
    "Grid",
    "LeafBoxes",
    "Schema",
    "TreePolicy",
    "available_schemas",
    "export_dot",
    "export_text",
    "float32_floor",
    "from_sklearn",
    "load_schema",
    "load_sklearn_model",
    "to_sklearn",
]
