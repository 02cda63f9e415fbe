"""``verify-export``: does an artifact route like the tree (and carry its hashes)?

Three independent checks, all of which must agree for exit 0:

1. **Recompute.** The artifact is read back into node arrays (children,
   features, float32 thresholds, actions), compared node by node with the
   arrays of the tree (:func:`~xain_verify.deploy._routing.differences`
   names each differing node: a threshold moved by one ulp is
   ``node 17: threshold ... (1 ulp above)``). The artifact must also be
   byte for byte what the exporter writes for the arrays it holds, so that
   nothing outside the arrays (an edited comparison, an added line) can
   hide, and so that the compiler only ever sees generated text.
2. **Hashes.** The tree content hash, schema name and hash it records
   must be the tree's; with ``certificate``, the certificate must belong to
   the tree and be the one the artifact records.
3. **Run.** The artifact itself runs (the header compiled by the system
   compiler, the model in onnxruntime) on :func:`equivalence_states`, and
   every action is compared with ``TreePolicy.predict``.
"""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import read_input
from .._limits import MAX_EXPORT_BYTES
from ..exceptions import ExitCode, InputError
from . import _c, _onnx
from ._identity import NO_CERTIFICATE, Identity, certificate_hash_for
from ._routing import differences, routing
from ._states import equivalence_states

#: Largest artifact read (a 500,000-node header is about 40 MB).


@dataclass
class ExportCheck:
    """The outcome of :func:`verify_export`.

    Attributes
    ----------
    kind : str
        ``"c"`` or ``"onnx"``; ``style`` is the header's style (``walk`` or ``nested``).
    identity : Identity
        The hashes the artifact records.
    changes : list of str
        Every disagreement: a hash, a node, a state decided differently, a
        header that does not compile. Empty when verified.
    warnings : list of str
        What was not checked (a certificate the artifact names but that was not given).
    states : dict
        States run per kind (``leaf interiors``, ``threshold neighbours``, ``random``).
    disagreements : int
        States on which the artifact's action differs from the tree's.
    runner : str
        What ran the artifact (the compiler command, or onnxruntime and its version).
    """

    kind: str
    style: str | None
    identity: Identity
    changes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    states: dict = field(default_factory=dict)
    disagreements: int = 0
    runner: str = ""

    @property
    def verified(self) -> bool:
        return not self.changes

    @property
    def exit_code(self) -> ExitCode:
        return ExitCode.OK if self.verified else ExitCode.VIOLATED


def _first_difference(expected: bytes | str, got: bytes | str) -> str:
    if isinstance(expected, str):
        a, b = expected.split("\n"), got.split("\n")
        k = next(
            (i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), min(len(a), len(b))
        )
        want = a[k][:60] if k < len(a) else "the end of the file"
        return f"line {k + 1} (expected {want!r})"
    k = next((i for i, (x, y) in enumerate(zip(expected, got, strict=False)) if x != y), None)
    return f"byte {k if k is not None else min(len(expected), len(got))}"


def verify_export(
    artifact: str | os.PathLike[str],
    tree,
    *,
    certificate: str | os.PathLike[str] | None = None,
    n_random: int = 100_000,
    seed: int = 0,
) -> ExportCheck:
    """Check that ``artifact`` (a C header or ONNX model written by export) is ``tree``.

    Parameters
    ----------
    artifact : path
        The ``.h`` or ``.onnx`` file.
    tree : TreePolicy
        The tree it should be an export of.
    certificate : path, optional
        The certificate the artifact should be bound to (it must certify ``tree``).
    n_random : int, default=100_000
        Random domain states added to the leaf and threshold states.
    seed : int, default=0
        Seed of the random states.

    Returns
    -------
    ExportCheck
        ``verified`` only if the arrays, the hashes and every state agree.

    Raises
    ------
    InputError
        An artifact that is not an export as xain-verify writes it (or was
        reformatted or edited outside its numbers), a certificate of another
        tree, no C compiler for a header.

    Examples
    --------
    >>> from xain_verify import TreePolicy
    >>> tree = TreePolicy.load("trees/crowdnav/xain.json")       # doctest: +SKIP
    >>> result = verify_export("xain_policy.h", tree)             # doctest: +SKIP
    >>> result.verified, result.changes, result.states["random"]  # doctest: +SKIP
    (True, [], 100000)
    """
    path = Path(artifact)
    try:
        return _verify(path, tree, certificate, n_random, seed)
    except InputError as exc:
        raise exc.located(path=path) from None


def _verify(path: Path, tree, certificate, n_random: int, seed: int) -> ExportCheck:
    data = read_input(path, kind="export", max_bytes=MAX_EXPORT_BYTES)
    schema = tree.schema
    dims = dict(n_features=schema.n_features, n_actions=schema.n_actions)
    if _c.is_c_export(data):
        try:
            text = data.decode("ascii")
        except UnicodeDecodeError:
            raise InputError(
                "not an ASCII header", fix="regenerate it with export --to c"
            ) from None
        got, ident, style = _c.read_c(text, **dims)
        kind, artifact = "c", text
    elif _onnx.is_onnx_export(data):
        got, ident = _onnx.read_onnx(data, **dims)
        kind, style, artifact = "onnx", None, data
    else:
        raise InputError(
            "not an xain-verify export (neither a header of export --to c nor a model of "
            "export --to onnx)",
            fix="give the file `xain-verify export TREE --to c|onnx` wrote",
        )
    out = ExportCheck(kind=kind, style=style, identity=ident)
    # A certificate of another tree is bad input whatever the artifact says.
    cert_hash = None if certificate is None else certificate_hash_for(tree, certificate)
    for what, recorded, actual in (
        ("schema name", ident.schema_name, schema.name),
        ("schema hash", ident.schema_hash, schema.hash),
    ):
        if recorded != actual:
            out.changes.append(f"{what}: {recorded} in the artifact, {actual} for the tree")
    if out.changes:
        return out  # another schema: nothing below can be compared
    again = (
        _c.to_c(got, ident, schema, style=style)
        if kind == "c"
        else _onnx.to_onnx(got, ident, schema)
    )
    if again != artifact:
        raise InputError(
            f"not as export --to {kind} writes it: {_first_difference(again, artifact)}",
            fix=f"regenerate it with `xain-verify export TREE --to {kind}`; never edit an export",
        )
    if ident.tree_hash != tree.content_hash:
        out.changes.append(
            f"tree hash: {ident.tree_hash} in the artifact, the tree is {tree.content_hash}"
        )
    if cert_hash is not None and ident.certificate_hash != cert_hash:
        recorded = ident.certificate_hash or "no certificate"
        out.changes.append(f"certificate: the artifact is bound to {recorded}, not to {cert_hash}")
    elif cert_hash is None and ident.certificate_hash != NO_CERTIFICATE:
        out.warnings.append(
            f"the artifact is bound to certificate {ident.certificate_hash}, not checked: "
            "pass --certificate"
        )
    out.changes += differences(routing(tree), got)
    states = equivalence_states(tree, n_random=n_random, seed=seed)
    run, out.runner = _runner(kind, artifact, schema.n_features, out)
    if run is None:
        return out
    for name, X in states.items():
        out.states[name] = int(X.shape[0])
        if not X.shape[0]:
            continue
        want, have = tree.predict(X), run(X)
        bad = np.flatnonzero(want != have)
        out.disagreements += int(bad.size)
        if bad.size:
            i = int(bad[0])
            leaf = int(tree.apply(X[i])[0])
            out.changes.append(
                f"{bad.size} of {X.shape[0]} {name} states decided differently; the first "
                f"(#{i}, tree leaf {leaf}) gets action {have[i]} from the artifact, "
                f"{want[i]} from the tree"
            )
    return out


def _runner(kind: str, artifact, n_features: int, out: ExportCheck):
    if kind == "onnx":
        import onnxruntime

        return _onnx.onnx_runner(artifact), f"onnxruntime {onnxruntime.__version__}"
    from ._compile import WARNING_FLAGS, compile_header, require_compiler

    cc = require_compiler()
    label = " ".join([*cc, *WARNING_FLAGS, "-O2", os.environ.get("CFLAGS", "")]).strip()
    try:
        compiled = compile_header(artifact, n_features=n_features, cc=cc)
    except subprocess.CalledProcessError as exc:
        first = (exc.stderr or "").strip().splitlines()[:1]
        out.changes.append(
            f"the header does not compile cleanly with {label}: {' '.join(first)[:200]}"
        )
        return None, label
    except subprocess.TimeoutExpired:
        out.changes.append(f"compiling the header with {label} timed out")
        return None, label
    return compiled.run, label
