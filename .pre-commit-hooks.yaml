# pre-commit hooks that other repositories use to gate their tree policies.
# In a repository's .pre-commit-config.yaml (docs/ci.md: the URL, the release tags):
#   - repo: <git URL of xain-verify>
#     rev: v0.1.0
#     hooks:
#       - id: xain-verify-check
# No `files:` pattern is needed: the hook gets every changed file and checks those that
# are trees, by content ("format": "xain-tree") or by the project's [[trees]] globs
# (xain-verify.toml or [tool.xain-verify]); it names every other file it was given and
# says so when none was a tree. A changed configuration or configured spec file re-checks
# every configured tree.
- id: xain-verify-check
  name: xain-verify check (tree policies against their specs)
  description: >-
    Verify every changed tree file against every shipped spec for its schema and the
    project's configured specs; fails on a violated (exit 1), undecided (exit 3) or
    unreadable (exit 2) tree.
  entry: xain-verify check --select --show 5
  language: python
  types: [file]
  pass_filenames: true
  require_serial: true
  verbose: true
