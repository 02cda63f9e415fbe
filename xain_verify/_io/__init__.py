"""Small file helpers: reading inputs, writing outputs, path checks, text, JSON and TOML.

One concept per module: :mod:`._read` (the one bounded reader of input files:
regular files only, size-capped), :mod:`._atomic` (atomic writes),
:mod:`._outputs` (the output transaction: a failed command leaves nothing),
:mod:`._paths` (output and input checks, the files a document may name,
shipped data folders), :mod:`._text` (:func:`printable`), :mod:`._json`
(canonical JSON, hashes, the untrusted-JSON reader) and :mod:`._toml` (the
TOML reader and :class:`TableReader`). Import from ``xain_verify._io``; the
submodules are private.
"""

from ._atomic import atomic_open, atomic_write_bytes, atomic_write_text
from ._json import canonical_json, file_sha256, nan_to_null, parse_json, read_json, sha256_hex
from ._outputs import (
    OutputTransaction,
    current_transaction,
    output_transaction,
    outside_transaction,
    record_output,
)
from ._paths import (
    check_input_file,
    check_output_dir,
    check_output_path,
    document_roots,
    named_file,
    repo_data_dir,
    resolve_data_file,
    safe_filename,
)
from ._read import open_regular, read_input
from ._text import printable
from ._toml import TableReader, read_toml, toml_position

__all__ = [
    "OutputTransaction",
    "TableReader",
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "canonical_json",
    "check_input_file",
    "check_output_dir",
    "check_output_path",
    "current_transaction",
    "document_roots",
    "file_sha256",
    "named_file",
    "nan_to_null",
    "open_regular",
    "output_transaction",
    "outside_transaction",
    "parse_json",
    "printable",
    "read_input",
    "read_json",
    "read_toml",
    "record_output",
    "repo_data_dir",
    "resolve_data_file",
    "safe_filename",
    "sha256_hex",
    "toml_position",
]
