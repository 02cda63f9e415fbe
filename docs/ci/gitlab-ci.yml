# Gate a repository's tree policies with xain-verify (docs/ci.md): add this job to
# .gitlab-ci.yml, and set the CI/CD variable XAIN_VERIFY_URL (Settings > CI/CD >
# Variables) to the git URL you get xain-verify from; XAIN_VERIFY_REV is a release tag.
# The JUnit report shows each tree and spec as a test in the merge request.
xain-verify:
  image: python:3.11
  variables:
    XAIN_VERIFY_REV: v0.1.0
  script:
    - python -m pip install "xain-verify @ git+${XAIN_VERIFY_URL}@${XAIN_VERIFY_REV}"
    - xain-verify check --format junit -o xain-verify.junit.xml
    - git ls-files -z '*.cert.json' | xargs -0 -r -n 1 xain-verify verify-certificate --require-shipped
  artifacts:
    when: always
    reports:
      junit: xain-verify.junit.xml
