"""The tree model: policy schemas and the tree-policy artifact."""

from ._schema import Action, Feature, Grid, Schema, available_schemas, load_schema
from ._tree import LeafBoxes, TreePolicy, float32_floor

__all__ = [
    "Action",
    "Feature",
    "Grid",
    "LeafBoxes",
    "Schema",
    "TreePolicy",
    "available_schemas",
    "float32_floor",
    "load_schema",
]
