"""The HTML report in a real browser (headless Chromium): what a person sees is what the
JSON report says, the filters work with and without JavaScript, the page loads nothing
from the network, and no string from a file runs as code."""

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from support import REPO, run_cli

MVIPER = REPO / "trees" / "crowdnav" / "mviper.json"


def open_page(browser, path: Path, *, javascript=True):
    """A page showing ``path`` in a fresh context; every request is recorded in
    ``page.requests`` and every console message in ``page.messages``."""
    context = browser.new_context(
        java_script_enabled=javascript, viewport={"width": 1280, "height": 900}
    )
    page = context.new_page()
    page.requests, page.messages = [], []
    page.on("request", lambda r: page.requests.append(r.url))
    page.on("console", lambda m: page.messages.append(m.text))
    page.on("pageerror", lambda e: page.messages.append(str(e)))
    page.goto(path.resolve().as_uri())
    return page


@pytest.fixture(scope="module")
def page_files(tmp_path_factory, mviper_check, collision_replay, heldout_eval):
    """The report of the shipped check alone, and with the replay and the held-out eval."""
    out = tmp_path_factory.mktemp("html")
    report, _ = mviper_check
    plain, full = out / "plain.html", out / "full.html"
    root = ["--root", MVIPER.parent]  # the report names the shipped tree's path
    code, _, err = run_cli("report", report, *root, "-o", plain)
    assert code == 0, err
    code, _, err = run_cli(
        "report", report, *root, "--replay", collision_replay[0], "--eval", heldout_eval[0],
        "-o", full,
    )  # fmt: skip
    assert code == 0, err
    return plain, full


def _visible(page) -> int:
    return page.evaluate(
        "() => [...document.querySelectorAll('.viol')].filter(c => c.getClientRects().length).length"
    )


def _counts(doc) -> dict:
    return {s["name"]: len(s["violations"]) for s in doc["trees"][0]["specs"]}


def test_counts_and_grids_match_the_json_report(browser, page_files, mviper_check):
    _, doc = mviper_check
    page = open_page(browser, page_files[0])
    total = sum(_counts(doc).values())
    assert page.locator(".viol").count() == total
    assert page.text_content("#n-violations") == f"{total:,}"
    assert page.text_content("#verdict") == doc["verdict"]
    for si, spec in enumerate(doc["trees"][0]["specs"]):
        section = page.locator(f"#t0s{si}")
        cards = section.locator(".viol")
        assert cards.count() == len(spec["violations"]), spec["name"]
        # The leaf ids in the page are the JSON report's, in its order.
        ids = [int(x) for x in cards.evaluate_all("cs => cs.map(c => c.dataset.leaf)")]
        assert ids == [v["leaf"] for v in spec["violations"]]
    # Each violation: one polar grid per frame, occupied cells as the witness has them.
    frames = doc["trees"][0]["grid"]["frames"]
    grids = page.locator(".viol svg.grid")
    assert grids.count() == total * len(frames)
    first = doc["trees"][0]["specs"][0]["violations"][0]
    card = page.locator(f"#t0s0l{first['leaf']}")
    occupied = card.locator("svg.grid").evaluate_all(
        "gs => gs.map(g => g.querySelectorAll('use.occ').length)"
    )
    assert occupied == [len(cells) for cells in first["witness"]["grid"]]
    assert card.locator("svg.grid .goal").count() == 1  # the goal in frame t
    assert card.locator("ul.rules li").count() >= 1
    assert card.locator(".act.pick").text_content() == first["action"]
    assert card.locator("ul.tv li.focus").count() == 1  # the leaf in the tree view
    assert page.requests == [page_files[0].resolve().as_uri()]  # nothing from the network
    assert not page.messages, page.messages  # no script error, no CSP violation


def test_filters_by_spec_action_and_leaf_id(browser, page_files, mviper_check):
    _, doc = mviper_check
    counts = _counts(doc)
    page = open_page(browser, page_files[0])
    names = sorted(counts)
    total = sum(counts.values())
    assert page.text_content("#shown") == f"{total} of {total} violations shown"
    for i, name in enumerate(names):
        page.check(f"#fs-{i}")
        assert _visible(page) == counts[name], name
        assert page.text_content("#shown") == f"{counts[name]} of {total} violations shown"
    collision = names.index("collision")
    page.check(f"#fs-{collision}")
    actions = page.locator("#filters input[name=action]").evaluate_all(
        "xs => xs.map(x => x.parentElement.textContent.trim().split(' ')[0])"
    )
    forward = actions.index("forward") - 1  # the first radio is "all"
    page.check(f"#fa-{forward}")
    spec = next(s for s in doc["trees"][0]["specs"] if s["name"] == "collision")
    expected = sum(v["action"] == "forward" for v in spec["violations"])
    assert expected > 0 and _visible(page) == expected
    page.check("#fs-all")
    page.check("#fa-all")
    leaf = spec["violations"][3]["leaf"]
    page.fill("#leaf-search", str(leaf))
    in_specs = sum(
        any(v["leaf"] == leaf for v in s["violations"]) for s in doc["trees"][0]["specs"]
    )
    assert _visible(page) == in_specs >= 1
    page.fill("#leaf-search", "")
    assert _visible(page) == total


def test_static_parts_work_without_javascript(browser, page_files, mviper_check):
    _, doc = mviper_check
    counts = _counts(doc)
    page = open_page(browser, page_files[0], javascript=False)
    assert page.locator(".viol").count() == sum(counts.values())
    # The spec and action filters are CSS: they work with JavaScript off.
    i = sorted(counts).index("blocking")
    page.check(f"#fs-{i}")
    assert _visible(page) == counts["blocking"]
    # The leaf search is the leaf index: a link to every violation.
    links = page.locator("#leaf-index a")
    assert links.count() == sum(counts.values())
    href = links.first.get_attribute("href")
    assert page.locator(href).count() == 1


def test_replayed_scene_and_heldout_eval(browser, page_files, collision_replay, heldout_eval):
    _, rep = collision_replay
    _, ev = heldout_eval
    page = open_page(browser, page_files[1])
    card = page.locator(f"#t0s{_spec_index(page, 'collision')}l{rep['leaf']}")
    scene = card.locator(".replay svg.scene")
    assert scene.count() == 1
    steps = len(rep["scene"]["actions"])
    assert scene.locator("polygon.fp").count() == steps + 1  # a footprint per pose
    assert scene.locator("polygon.fp-bad").count() == len(rep["forbidden_steps"]) >= 1
    assert scene.locator("line.hd").count() == steps + 1  # and a heading tick
    assert rep["consequence"] in card.locator(".replay").text_content()
    assert page.locator("#replays tbody tr").count() == 1
    # Table I: a row per world and policy; thumbnails of the checked tree, failures first.
    assert page.locator("#eval0 table.tab1 tbody tr").count() == len(ev["results"])
    tree_run = next(r for r in ev["results"] if r["content_hash"])
    thumbs = page.locator("#eval0 .thumb")
    assert thumbs.count() == len(tree_run["episodes"])
    note = page.locator("#eval0 .note").first.text_content()
    assert note.startswith(f"{len(tree_run['episodes'])} of {len(tree_run['episodes'])} episodes")
    events = [e["event"] for e in tree_run["episodes"]]
    shown = thumbs.locator("figcaption").all_text_contents()
    failures = sum(e != "goal" for e in events)
    assert all("goal" not in s for s in shown[:failures])
    assert not page.messages, page.messages


def _spec_index(page, name) -> int:
    titles = page.locator("section.spec h3").all_text_contents()
    return next(i for i, t in enumerate(titles) if t.split()[1] == name)


def _non_blank(png: bytes, *, min_colours=8, min_ink=0.02) -> None:
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    colours = len(np.unique(img.reshape(-1, 3), axis=0))
    ink = float((img.sum(2) < 600).mean())  # share of pixels that are not (near) white
    assert colours >= min_colours and ink >= min_ink, (colours, ink)


def test_screenshots_are_not_blank(browser, page_files):
    page = open_page(browser, page_files[1])
    _non_blank(page.screenshot())
    card = page.locator(".viol").first
    card.scroll_into_view_if_needed()
    _non_blank(card.screenshot(), min_ink=0.05)
    scene = page.locator(".replay svg.scene").first
    scene.scroll_into_view_if_needed()
    # Witnesses sit inside their box now (goal up to 10 m away): the scene spans more
    # metres and its ink share falls; the colour count still tells it from a blank one.
    _non_blank(scene.screenshot(), min_ink=0.002)
    thumbs = page.locator("#eval0 .thumbs").first
    thumbs.scroll_into_view_if_needed()
    _non_blank(thumbs.screenshot())


XSS = '<script>window.__xss = 1</script><img src=x onerror="window.__xss = 2">'


def test_strings_from_files_never_run(browser, tmp_path, mviper_check):
    """A tree whose provenance and a report whose spec name, tree path and spec source hold
    markup: the page shows them as text and runs none of it."""
    from xain_verify import TreePolicy

    tree = TreePolicy.load(MVIPER)
    tree = tree.replace(provenance={**tree.provenance, "note": XSS, XSS: "key too"})
    bad_tree = tmp_path / "tree.json"
    tree.save(bad_tree)
    _, doc = mviper_check
    doc = json.loads(json.dumps(doc))
    t = doc["trees"][0]
    t["path"] = XSS
    t["content_hash"] = tree.content_hash
    t["specs"][1]["name"] = XSS
    t["specs"][1]["source"] = XSS
    report = tmp_path / "report.json"
    report.write_text(json.dumps(doc))
    out = tmp_path / "xss.html"
    code, _, err = run_cli("report", report, "--tree", bad_tree, "-o", out)
    assert code == 0, err
    assert "<script>window" not in out.read_text()
    page = open_page(browser, out)
    assert page.evaluate("() => window.__xss") is None
    assert page.locator("img[src=x]").count() == 0
    text = page.text_content("body")
    assert text.count(XSS) >= 4  # provenance value and key, spec name, tree path
    assert page.locator("script").count() == 1  # the page's own
