# Gate a repository's tree policies with xain-verify (docs/ci.md).
# Copy to .github/workflows/xain-verify.yml. Set the repository variable XAIN_VERIFY_URL
# (Settings > Secrets and variables > Actions > Variables) to the git URL you get
# xain-verify from; XAIN_VERIFY_REV is one of its release tags (docs/ci.md, "Releases").
# The specs, parameters and tree globs come from the repository's xain-verify.toml
# (or [tool.xain-verify] in pyproject.toml).
name: xain-verify

on:
  push:
  pull_request:

permissions:
  contents: read
  security-events: write  # upload-sarif: each violating leaf becomes a code-scanning alert

jobs:
  gate:
    runs-on: ubuntu-latest
    env:
      XAIN_VERIFY_URL: ${{ vars.XAIN_VERIFY_URL }}
      XAIN_VERIFY_REV: v0.1.0
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install xain-verify
        run: python -m pip install "xain-verify @ git+${XAIN_VERIFY_URL}@${XAIN_VERIFY_REV}"
      - name: Check every configured tree against the shipped and configured specs
        run: xain-verify check --format sarif -o xain-verify.sarif
      - name: Verify the committed certificates; none may leave a shipped spec out
        run: |
          git ls-files -z '*.cert.json' | while IFS= read -r -d '' cert; do
            xain-verify verify-certificate "$cert" --require-shipped
          done
      - name: Upload the violations to code scanning
        if: always() && hashFiles('xain-verify.sarif') != ''
        uses: github/codeql-action/upload-sarif@v3
        with:
          sarif_file: xain-verify.sarif
          category: xain-verify
