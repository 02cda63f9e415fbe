# pre-commit hooks that other repositories use to gate their tree policies.
# In a repository's .pre-commit-config.yaml:
#   - repo: <url of xain-verify>
#     rev: <tag>
#     hooks:
#       - id: xain-verify-check
#         files: ^policies/.*\.json$     # where your tree files are
- id: xain-verify-check
  name: xain-verify check (tree policies against their specs)
  description: >-
    Verify every changed tree file against every shipped spec for its schema;
    fails on a violated (exit 1), undecided (exit 3) or unreadable (exit 2) tree.
  entry: xain-verify check --show 5
  language: python
  files: (^|/)trees/.*\.json$
  pass_filenames: true
  require_serial: true
