# .pre-commit-config.yaml of a repository whose tree policies xain-verify gates (docs/ci.md).
# Replace XAIN_VERIFY_URL by the git URL you get xain-verify from; rev is a release tag.
repos:
  - repo: XAIN_VERIFY_URL
    rev: v0.1.0
    hooks:
      - id: xain-verify-check
