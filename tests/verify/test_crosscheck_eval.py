"""The batched evaluators of the cross-check against their one-state references.

``_smtlib.holds_rows`` (each distinct term once, over the rows asserting it) must
equal ``_smtlib.holds`` row by row, and cvc5's evaluation by substitution
(``_Script.evaluate``) must equal both, on leaf queries of a shipped tree at
states inside, beside and outside the leaves: witnesses, states one float32 ulp
across a threshold, random domain states.
"""

import numpy as np
import pytest

from xain_verify import TreePolicy
from xain_verify.verify import _smtlib, check, default_specs

MVIPER = "trees/crowdnav/mviper.json"


@pytest.fixture(scope="module")
def cases():
    tree = TreePolicy.load(MVIPER)
    rep = check(tree, default_specs("crowdnav"))
    rng = np.random.default_rng(27_200)
    out = []
    for r in rep.trees[0].results:
        enc = _smtlib.TreeEncoding(tree, _smtlib.bound_spec(tree, r))
        leaves = rng.choice(tree.leaves, 40, replace=False).tolist()
        states = tree.schema.sample(40, random_state=rng).astype(np.float64)
        for v in r.violations[:20]:  # witnesses, each moved across its path's tests
            leaves.append(v.leaf)
            states = np.vstack([states, v.witness])
            for node, left in tree.path(v.leaf):
                f = int(tree.feature[node])
                x = v.witness.astype(np.float32).copy()
                t32 = np.float32(tree.threshold[node])  # nearest: either side of the threshold
                if tree.schema.integral[f]:
                    x[f] = np.floor(tree.threshold[node]) + (1 if left else 0)
                else:
                    x[f] = t32 if left != (t32 <= tree.threshold[node]) else np.nextafter(
                        t32, np.float32(np.inf if left else -np.inf)
                    )  # fmt: skip
                leaves.append(v.leaf)
                states = np.vstack([states, x.astype(np.float64)])
        bad = v.witness.copy()  # not a state: an integer feature with a fraction
        bad[2] = 1.5
        leaves.append(v.leaf)
        states = np.vstack([states, bad])
        out.append((enc, leaves, states))
    return out


def test_holds_rows_equals_holds(cases):
    seen = set()
    for enc, leaves, states in cases:
        queries = [[t for _, t in enc.leaf_assertions(k)] for k in leaves]
        got = _smtlib.holds_rows(queries, states)
        want = [_smtlib.holds(q, x) for q, x in zip(queries, states, strict=True)]
        assert got.tolist() == want
        seen |= set(want)
        typed = _smtlib.holds_rows(queries, states, kinds=enc.kind)
        assert typed.tolist() == [
            w and x[2] == int(x[2]) for w, x in zip(want, states, strict=True)
        ]
    assert seen == {True, False}


def test_cvc5_evaluation_equals_the_rational_one(cases):
    pytest.importorskip("cvc5")
    from xain_verify.verify._crosscheck import _Script

    for enc, leaves, states in cases:
        s = _Script(10.0)
        s.run("\n".join(enc.declarations()))
        queries = [[t for _, t in enc.leaf_assertions(k)] for k in leaves]
        feats = [enc.leaf_features(k) for k in leaves]
        got = s.evaluate(queries, feats, enc.kind, states)
        assert got == _smtlib.holds_rows(queries, states, kinds=enc.kind).tolist()
        assert got[-1] is False
