"""Deploy a certified tree: C and ONNX exports that provably route like it.

An export is generated from the node arrays the tree's content hash covers,
with every threshold as the float32 value the tree compares against, and it
records the tree's, the schema's and (optionally) the certificate's hashes.
:func:`verify_export` reads an artifact back, compares it with the tree node
by node, checks its hashes and runs it (compiled, or in onnxruntime) on
every leaf, both float32 sides of every threshold and random states.

>>> from xain_verify import TreePolicy
>>> from xain_verify.deploy import export_c
>>> tree = TreePolicy.load("trees/examples/handbuilt.json")
>>> header = export_c(tree)
>>> "int xain_policy(const float obs[XAIN_POLICY_N_FEATURES])" in header
True

Formats and guarantees: ``docs/deploy.md``. ``onnx`` and ``onnxruntime``
come with the ``deploy`` extra; the C export needs nothing.
"""

from __future__ import annotations

import os

from ._c import DEFAULT_STYLE
from ._identity import identity as _identity
from ._routing import routing as _routing
from ._states import equivalence_states
from ._verify import ExportCheck, verify_export

__all__ = [
    "ExportCheck",
    "equivalence_states",
    "export_c",
    "export_onnx",
    "verify_export",
]


def export_c(
    tree, *, certificate: str | os.PathLike[str] | None = None, style: str = DEFAULT_STYLE
) -> str:
    """The tree as a dependency-free C99 header defining ``int xain_policy(const float obs[N])``.

    Parameters
    ----------
    tree : TreePolicy
    certificate : path, optional
        A certificate of ``tree`` (``check --certificate``) whose file hash the
        header records; one for another tree is refused.
    style : {"nested", "walk"}, default="nested"
        Nested if-else (the faster at the shipped trees' sizes) or a
        branch-free, constant-time table walk; the same routing.

    Returns
    -------
    str
        The header text.

    Raises
    ------
    InputError
        A certificate that does not certify ``tree``.
    """
    from ._c import to_c

    return to_c(_routing(tree), _identity(tree, certificate=certificate), tree.schema, style=style)


def export_onnx(tree, *, certificate: str | os.PathLike[str] | None = None) -> bytes:
    """The tree as a serialized ONNX model (``ai.onnx.ml`` TreeEnsembleClassifier).

    Input ``obs`` (float32, ``[N, n_features]``), outputs ``action`` (int64)
    and ``scores``; the hashes are in ``metadata_props``. Needs ``onnx``
    (the ``deploy`` extra).

    Raises
    ------
    InputError
        A certificate that does not certify ``tree``.
    """
    from ._onnx import to_onnx

    return to_onnx(_routing(tree), _identity(tree, certificate=certificate), tree.schema)
