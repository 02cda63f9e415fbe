"""Small file helpers: atomic writes, path checks, terminal-safe text, JSON and TOML.

One concept per module: :mod:`._atomic` (atomic writes), :mod:`._paths`
(output and input checks, shipped data folders), :mod:`._text`
(:func:`printable`), :mod:`._json` (canonical JSON, hashes, the untrusted-JSON
reader) and :mod:`._toml` (the TOML reader and :class:`TableReader`). Import
from ``xain_verify._io``; the submodules are private.
"""

from ._atomic import atomic_open, atomic_write_bytes, atomic_write_text
from ._json import canonical_json, file_sha256, nan_to_null, parse_json, sha256_hex
from ._paths import (
    check_input_file,
    check_output_dir,
    check_output_path,
    repo_data_dir,
    resolve_data_file,
    safe_filename,
)
from ._read import open_regular, read_input, read_json
from ._text import printable
from ._toml import TableReader, read_toml, toml_position

__all__ = [
    "TableReader",
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "canonical_json",
    "check_input_file",
    "check_output_dir",
    "check_output_path",
    "file_sha256",
    "nan_to_null",
    "open_regular",
    "parse_json",
    "printable",
    "read_input",
    "read_json",
    "read_toml",
    "repo_data_dir",
    "resolve_data_file",
    "safe_filename",
    "sha256_hex",
    "toml_position",
]
