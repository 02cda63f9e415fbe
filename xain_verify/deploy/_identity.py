"""What an export is an export of: the hashes it carries, and the certificate it is bound to.

Every artifact (C header, ONNX model) records the tree's content hash, the
schema's name and hash, and, when exported with a certificate, the sha256 of
the certificate file. The certificate must belong to the tree: one of its
entries has the tree's content hash and the schema's hash. Binding does not
re-run the proof (``verify-certificate`` does that); it makes the artifact say
which proof it claims, so that ``verify-export`` can hold it to it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .._io import file_sha256
from .._version import __version__
from ..exceptions import InputError

#: The value of the certificate hash when an export carries no certificate.
NO_CERTIFICATE = ""


@dataclass(frozen=True)
class Identity:
    """The hashes an artifact carries (all ``sha256:...`` strings).

    ``certificate_hash`` is :data:`NO_CERTIFICATE` (empty) when the export was
    made without ``--certificate``. ``tool_version`` is the xain-verify that
    wrote it (informational: it is not compared).
    """

    tree_hash: str
    schema_name: str
    schema_hash: str
    certificate_hash: str = NO_CERTIFICATE
    tool_version: str = __version__


def identity(tree, *, certificate: str | os.PathLike[str] | None = None) -> Identity:
    """The identity of an export of ``tree``, bound to ``certificate`` if given.

    Raises
    ------
    InputError
        A certificate that does not load, or that certifies other trees (or
        this tree over another schema version): exit 2, nothing is written.
    """
    cert_hash = NO_CERTIFICATE
    if certificate is not None:
        cert_hash = certificate_hash_for(tree, certificate)
    return Identity(
        tree_hash=tree.content_hash,
        schema_name=tree.schema.name,
        schema_hash=tree.schema.hash,
        certificate_hash=cert_hash,
    )


def certificate_hash_for(tree, certificate: str | os.PathLike[str]) -> str:
    """The file hash of ``certificate`` after checking that it certifies ``tree``."""
    from ..verify import load_certificate

    path = Path(certificate)
    doc = load_certificate(path)
    entries = [t for t in doc["trees"] if t["content_hash"] == tree.content_hash]
    if not entries:
        certified = ", ".join(t["content_hash"][:19] for t in doc["trees"])
        raise InputError(
            f"the certificate is for {certified}, not for this tree ({tree.content_hash[:19]})",
            path=path,
            where="trees[].content_hash",
            fix="give the certificate `check --certificate` wrote for this tree",
        )
    if not any(t["schema_hash"] == tree.schema.hash for t in entries):
        raise InputError(
            f"the certificate was made over another version of schema {tree.schema.name!r}",
            path=path,
            where="trees[].schema_hash",
            fix="re-check the tree and write a new certificate",
        )
    return file_sha256(path)
