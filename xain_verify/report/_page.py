"""The HTML page: one self-contained file (inline CSS, JS and SVG; no network access).

Escaping: every string that comes from a file (tree provenance, paths, spec
names and text, schema names, eval policy names, replay sentences) goes
through :func:`~._draw.esc` (the standard library's ``html.escape`` with
quotes) at the one place it is written into the page; ids, classes and
``data-`` attributes are built from indices, never from file strings, and
the only script is the page's own. The standard library is used instead of
a template engine so that ``check --html`` works on the core install
(numpy, scikit-learn, z3); the page is assembled by small functions, one per
part, which is where a template engine's escaping would sit.

Filters: spec and action are radio buttons read by CSS (``:has()``), so they
work with JavaScript off; the leaf-id search and the "N of M shown" counter
need JavaScript, and with it off the leaf index (links to every violation)
is the search.
"""

from __future__ import annotations

import json
import math
import secrets

import numpy as np

from ._draw import GridGeometry, esc, scene_svg
from ._rules import grid_needs, path_bounds, readable_rules, tree_view_html

#: Thumbnails per world and policy in the eval section (failures first).
MAX_THUMBNAILS = 12


def render(report, *, trees: dict, specs: dict, evals=(), replays=(), title: str) -> str:
    """The page for ``report``.

    Parameters
    ----------
    report : Report
    trees : dict
        Content hash -> TreePolicy of every tree of the report.
    specs : dict
        ``(tree index, spec index)`` -> BoundSpec, or None where the spec
        file the report names is gone or changed (its text is not shown).
    evals : list of EvalFile
    replays : list of Replay
    title : str
    """
    page = _Page(report, trees, specs, list(evals), list(replays))
    return page.html(title)


class _Page:
    def __init__(self, report, trees, specs, evals, replays) -> None:
        self.report, self.trees, self.specs = report, trees, specs
        self.evals, self.replays = evals, replays
        self.spec_names = sorted({r.name for t in report.trees for r in t.results})
        self.action_names = []
        for t in report.trees:
            for a in trees[t.content_hash].schema.action_names:
                if a not in self.action_names:
                    self.action_names.append(a)
        self.geoms: dict = {}
        self.replay_of = {(r.tree, r.spec, r.leaf): r for r in replays}
        self.n_violations = sum(len(r.violations) for t in report.trees for r in t.results)

    # ------------------------------------------------------------------ page

    def html(self, title: str) -> str:
        body = [
            self.header(title),
            self.filters(),
            *(self.tree_section(ti, t) for ti, t in enumerate(self.report.trees)),
            self.replay_section(),
            *(self.eval_section(k, e) for k, e in enumerate(self.evals)),
            self.leaf_index(),
        ]
        defs = "".join(g.defs() for g in self.geoms.values())
        # No network: the page may load nothing. Only the script carrying this page's nonce
        # runs, so a file string that got past escaping still could not run.
        nonce = secrets.token_urlsafe(18)
        csp = (
            f"default-src 'none'; style-src 'unsafe-inline'; script-src 'nonce-{nonce}'; "
            "img-src data:"
        )
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<meta http-equiv="Content-Security-Policy" content="{csp}">'
            f"<title>{esc(title)}</title><style>{_CSS}{self.filter_css()}"
            f"{''.join(g.background_css() for g in self.geoms.values())}</style></head><body>"
            f'<svg width="0" height="0" style="position:absolute" aria-hidden="true"><defs>{defs}'
            "</defs></svg>"
            + "".join(body)
            + f'<script nonce="{nonce}">{_JS}</script></body></html>\n'
        )

    def header(self, title: str) -> str:
        r = self.report
        v = ", ".join(f"{esc(k)} {esc(x)}" for k, x in _versions(r).items())
        rows = []
        for ti, t in enumerate(r.trees):
            for si, res in enumerate(t.results):
                rows.append(
                    f'<tr><td><a href="#t{ti}">{esc(t.path or t.content_hash[:19])}</a></td>'
                    f'<td><a href="#t{ti}s{si}">{esc(res.name)}</a></td>'
                    f'<td><span class="badge {_verdict_class(res.outcome)}">'
                    f"{esc(res.outcome)}</span></td>"
                    f'<td class="num">{len(res.violations):,}</td>'
                    f'<td class="num">{len(res.undecided):,}</td>'
                    f'<td class="num">{res.leaves:,}</td>'
                    f'<td class="num">{res.time_s * 1000:.1f} ms</td></tr>'
                )
        return (
            f"<header><h1>{esc(title)}</h1>"
            f'<p>Verdict: <span class="badge {_verdict_class(r.verdict)}" id="verdict">'
            f"{esc(r.verdict)}</span> (exit {int(r.exit_code)}): "
            f'<span id="n-violations">{self.n_violations:,}</span> violations in '
            f"{len(r.trees)} tree(s).{f' {v}.' if v else ''}</p>"
            '<table class="summary"><thead><tr><th>tree</th><th>spec</th><th>verdict</th>'
            "<th>violating leaves</th><th>undecided</th><th>leaves</th><th>time</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>"
            f"{_HOW_TO_READ}</header>"
        )

    # ------------------------------------------------------------------ filters

    def filters(self) -> str:
        def group(name, prefix, values, counts):
            items = [
                f'<label><input type="radio" name="{name}" id="{prefix}-all" value="" checked> '
                f"all</label>"
            ]
            for i, v in enumerate(values):
                items.append(
                    f'<label><input type="radio" name="{name}" id="{prefix}-{i}" value="{i}"> '
                    f'{esc(v)} <span class="count">({counts.get(i, 0):,})</span></label>'
                )
            return "".join(items)

        spec_counts: dict[int, int] = {}
        action_counts: dict[int, int] = {}
        for t in self.report.trees:
            for res in t.results:
                si = self.spec_names.index(res.name)
                spec_counts[si] = spec_counts.get(si, 0) + len(res.violations)
                for v in res.violations:
                    ai = self.action_names.index(v.action) if v.action in self.action_names else -1
                    action_counts[ai] = action_counts.get(ai, 0) + 1
        return (
            '<nav id="filters"><form>'
            f"<fieldset><legend>spec</legend>{group('spec', 'fs', self.spec_names, spec_counts)}"
            "</fieldset>"
            f"<fieldset><legend>tree action</legend>"
            f"{group('action', 'fa', self.action_names, action_counts)}</fieldset>"
            '<fieldset><legend>leaf id</legend><input type="search" id="leaf-search" '
            'placeholder="e.g. 142 or 142, 150" inputmode="numeric" size="16"> '
            '<a href="#leaf-index">leaf index</a></fieldset>'
            f'<p id="shown" aria-live="polite">{self.n_violations:,} violations</p>'
            "</form></nav>"
        )

    def filter_css(self) -> str:
        out = []
        for i in range(len(self.spec_names)):
            out.append(
                f'body:has(#fs-{i}:checked) .viol:not([data-spec="{i}"]),'
                f'body:has(#fs-{i}:checked) .spec:not([data-spec="{i}"]){{display:none}}'
            )
        for i in range(len(self.action_names)):
            out.append(f'body:has(#fa-{i}:checked) .viol:not([data-action="{i}"]){{display:none}}')
        return "".join(out)

    # ------------------------------------------------------------------ trees and specs

    def tree_section(self, ti: int, t) -> str:
        tree = self.trees[t.content_hash]
        prov = "".join(
            f"<tr><th>{esc(k)}</th><td>{esc(_clip(v if isinstance(v, str) else json.dumps(v)))}"
            "</td></tr>"
            for k, v in tree.provenance.items()
        )
        specs = "".join(self.spec_section(ti, si, t, r) for si, r in enumerate(t.results))
        return (
            f'<section class="tree" id="t{ti}"><h2>Tree {esc(t.path or "")}</h2>'
            f"<p>{t.nodes:,} nodes, {t.leaves:,} leaves, depth {tree.max_depth}, schema "
            f"<code>{esc(t.schema)}</code>, content <code>{esc(t.content_hash)}</code>. "
            f'Verdict: <span class="badge {_verdict_class(t.verdict)}">{esc(t.verdict)}</span></p>'
            f'<details class="prov"><summary>provenance</summary><table>{prov}</table></details>'
            f"{specs}</section>"
        )

    def spec_section(self, ti: int, si: int, t, r) -> str:
        bound = self.specs.get((ti, si))
        gi = self.spec_names.index(r.name)
        params = ", ".join(f"{esc(k)} = {esc(json.dumps(v))}" for k, v in r.parameters.items())
        if bound is not None:
            spec = bound.spec
            text = "".join(
                f"<dt>{esc(k)}</dt><dd><code>{esc(v)}</code></dd>" for k, v in spec.text.items()
            )
            forbidden = ", ".join(
                esc(bound.schema.action_names[a]) for a in sorted(bound.forbidden)
            )
            text = (
                f'<pre class="desc">{esc(spec.description.strip())}</pre><dl>{text}'
                f"<dt>forbidden actions</dt><dd>{forbidden or '(none)'}</dd></dl>"
            )
        else:
            text = (
                '<p class="warn">The spec file the report names is gone or has changed since '
                "the check; its text and forbidden actions are not shown.</p>"
            )
        counts = (
            f"{r.leaves:,} leaves: {r.unreachable:,} unreachable, {r.allowed:,} with an allowed "
            f"action, {r.by_intervals:,} decided by intervals, {r.z3_queries:,} z3 queries; "
            f"<b>{len(r.violations):,} violating</b>, {len(r.undecided):,} undecided"
        )
        und = "".join(
            f"<li>leaf {u.leaf} ({esc(u.action)}): {esc(u.reason)}</li>" for u in r.undecided
        )
        und = f'<ul class="undecided">{und}</ul>' if und else ""
        if r.outcome == "vacuous":
            und += '<p class="warn">Vacuous: no state satisfies the condition; this certifies nothing.</p>'
        viols = "".join(self.violation(ti, si, gi, t, r, bound, v) for v in r.violations)
        if viols and self.geoms:
            viols = _GRID_LEGEND + viols
        return (
            f'<section class="spec" id="t{ti}s{si}" data-spec="{gi}">'
            f'<h3>Spec {esc(r.name)} <span class="badge {_verdict_class(r.outcome)}">'
            f"{esc(r.outcome)}</span></h3>"
            f'<p class="src">{esc(r.source)}. Parameters: {params or "none"}.</p>{text}'
            f"<p>{counts}.</p>{und}{viols}</section>"
        )

    # ------------------------------------------------------------------ one violation

    def geometry(self, schema):
        g = schema.grid
        key = (g.rows, g.cols, tuple(g.row_edges_m), tuple(g.col_edges_deg), tuple(g.frames))
        if key not in self.geoms:
            self.geoms[key] = GridGeometry(len(self.geoms), g)
        return self.geoms[key]

    def violation(self, ti, si, gi, t, r, bound, v) -> str:
        tree = self.trees[t.content_hash]
        schema = tree.schema
        w = np.asarray(v.witness, dtype=np.float64)
        ai = self.action_names.index(v.action) if v.action in self.action_names else -1
        anchor = f"t{ti}s{si}l{v.leaf}"
        parts = [
            f'<article class="viol" id="{anchor}" data-spec="{gi}" data-action="{ai}" '
            f'data-leaf="{v.leaf}"><h4><a href="#{anchor}">leaf {v.leaf}</a>: '
            f'<span class="act bad">{esc(v.action)}</span> violates '
            f"<b>{esc(r.name)}</b> <small>found by {esc(v.found_by)}</small></h4>"
            '<div class="cols">'
        ]
        facts = []
        names = schema.feature_names
        gd = _index(schema, "goal_dist")
        gb = _index(schema, "goal_bearing")
        if gd is not None and gb is not None:
            b = float(w[gb])
            side = "left" if b > 0 else "right" if b < 0 else "ahead"
            facts.append(
                f"<tr><th>goal</th><td>{w[gd]:.3g} m away, bearing {b:+.3f} rad "
                f"({math.degrees(b):+.1f}°, {side})</td></tr>"
            )
        grid = schema.grid
        gidx = set() if grid is None else set(range(grid.offset, grid.offset + grid.size))
        for i, name in enumerate(names):
            if i in gidx or i in (gd, gb):
                continue
            feat = schema.features[i]
            val = f"{w[i]:.6g}"
            if "action" in feat.name and feat.kind == "int" and 0 <= w[i] < schema.n_actions:
                val += f" ({esc(schema.action_names[int(w[i])])})"
            facts.append(f"<tr><th>{esc(name)}</th><td>{val}</td></tr>")
        if grid is not None:
            geo = self.geometry(schema)
            frames = [
                w[grid.indices(k)].reshape(grid.rows, grid.cols) > 0.5
                for k in range(len(grid.frames))
            ]
            moving = [frames[k] != frames[k + 1] for k in range(len(frames) - 1)]
            moving.append(np.zeros_like(frames[0]))
            needs = grid_needs(tree, path_bounds(tree, v.leaf))
            goal = geo.goal_marker(w[gd], w[gb]) if gd is not None and gb is not None else ""
            svgs = "".join(
                geo.frame(
                    k,
                    frames[k],
                    moving[k],
                    needs[k],
                    goal if k == 0 else "",
                    f"frame {grid.frames[k]}: {int(frames[k].sum())} occupied cells",
                )
                for k in range(len(frames))
            )
            n_moving = int(sum(m.sum() for m in moving))
            facts.append(f"<tr><th>moving cells</th><td>{n_moving}</td></tr>")
            parts.append(f'<div class="frames">{svgs}</div>')
        parts.append(f'<div class="facts"><table>{"".join(facts)}</table>')
        parts.append(self.actions_html(schema, v.action, bound))
        rules = "".join(f"<li>{esc(x)}</li>" for x in readable_rules(tree, v.leaf))
        parts.append(
            f'<p class="h">The leaf\'s path as rules ({len(tree.path(v.leaf))} tests):</p>'
            f'<ul class="rules">{rules}</ul></div></div>'
        )
        parts.append(
            '<details class="tvw"><summary>Minimal tree view: the path to the leaf, every other '
            f"branch collapsed with its size</summary>{tree_view_html(tree, v.leaf)}</details>"
        )
        rep = self.replay_of.get((t.content_hash, r.name, v.leaf))
        if rep is not None:
            parts.append(self.replay_html(rep, tree, compact=True))
        parts.append("</article>")
        return "".join(parts)

    def actions_html(self, schema, action: str, bound) -> str:
        forbidden = None if bound is None else {schema.action_names[a] for a in bound.forbidden}
        chips = []
        for a in schema.action_names:
            cls = ["act"]
            if forbidden is not None:
                cls.append("bad" if a in forbidden else "ok")
            if a == action:
                cls.append("pick")
            chips.append(f'<span class="{" ".join(cls)}">{esc(a)}</span>')
        if forbidden is None:
            what = "(the forbidden actions are not known: the spec file is gone or changed)"
        else:
            what = f"forbids {len(forbidden)} of {schema.n_actions} actions here"
        return (
            f'<p class="h">The tree picks <b>{esc(action)}</b>; the spec {what}:</p>'
            f'<p class="acts">{"".join(chips)}</p>'
        )

    # ------------------------------------------------------------------ replays

    def replay_html(self, rep, tree, *, compact: bool) -> str:
        head = (
            f'<p class="h">Replayed in the simulator: the robot <b>{esc(rep.consequence)}</b>'
            if rep.realisable
            else f'<p class="h">Replay: not realisable ({esc(rep.reason)})'
        )
        if rep.searched:
            head += (
                f'. <span class="warn">The witness itself is not realisable '
                f"({esc(rep.witness_reason)}); a state of the same leaf on which the spec's "
                "condition holds was replayed instead.</span>"
            )
        head += "</p>"
        if rep.scene is None:
            return f'<div class="replay">{head}</div>'
        s = rep.scene
        fp = s.footprint
        steps = ", ".join(str(x) for x in rep.forbidden_steps[:20]) or "none"
        if len(rep.forbidden_steps) > 20:
            steps += f", ... ({len(rep.forbidden_steps)} in all)"
        picks = (
            f"the tree picks {esc(rep.tree_action)}"
            + (" as reported" if rep.tree_action == rep.action else f", not {esc(rep.action)}")
            if rep.tree_action
            else ""
        )
        svg = scene_svg(
            s,
            width=360 if compact else 520,
            footprint=fp,
            highlight=rep.forbidden_steps,
            label=f"replay of leaf {rep.leaf}: {rep.consequence}",
        )
        return (
            f'<div class="replay">{head}<div class="cols">{svg}<div>'
            f"<p>{len(s.actions)} step{'s' if len(s.actions) != 1 else ''} of 0.1 s; {picks}; "
            "observation "
            f"{'equals' if rep.observation_equal else 'differs from'} the state cell for cell. "
            f"Steps with the forbidden action while the condition holds: <b>{steps}</b> "
            f"(red).</p>{_scene_legend(s, rep.forbidden_steps)}</div></div></div>"
        )

    def replay_section(self) -> str:
        if not self.replays:
            return ""
        rows = []
        index = {t.content_hash: ti for ti, t in enumerate(self.report.trees)}
        for rep in self.replays:
            ti = index[rep.tree]
            si = [r.name for r in self.report.trees[ti].results].index(rep.spec)
            rows.append(
                f'<tr><td><a href="#t{ti}s{si}l{rep.leaf}">{esc(rep.spec)} #{rep.index}</a></td>'
                f"<td>{rep.leaf}</td><td>{esc(rep.action)}</td>"
                f"<td>{'yes' if rep.realisable else 'no'}"
                f"{' (a state of its leaf)' if rep.searched else ''}</td>"
                f"<td>{esc(rep.consequence or rep.reason)}</td></tr>"
            )
        good = sum(r.realisable for r in self.replays)
        return (
            f'<section id="replays"><h2>Replays</h2><p>{len(self.replays)} witness(es) replayed '
            f"in the simulator, {good} realisable. Each is drawn with its violation.</p>"
            "<table><thead><tr><th>witness</th><th>leaf</th><th>action</th><th>realisable</th>"
            f"<th>what happens</th></tr></thead><tbody>{''.join(rows)}</tbody></table></section>"
        )

    # ------------------------------------------------------------------ eval results

    def eval_section(self, k: int, e) -> str:
        from ..sim.metrics import TABLE_I, format_cell

        mine = {t.content_hash for t in self.report.trees}
        head = "".join(f"<th>{esc(title)}</th>" for _, title, _ in TABLE_I)
        rows = []
        for run in e.runs:
            ours = ' class="ours"' if run.content_hash in mine else ""
            cells = "".join(
                f'<td class="num">{esc(format_cell(run.summary, key, fmt))}</td>'
                for key, _, fmt in TABLE_I
            )
            rows.append(
                f"<tr{ours}><td>{esc(run.scenario)}</td><td>{esc(run.policy)}</td>"
                f'<td class="num">{run.summary["episodes"]}</td>{cells}</tr>'
            )
        for policy, summary in e.pooled:
            cells = "".join(
                f'<td class="num">{esc(format_cell(summary, key, fmt))}</td>'
                for key, _, fmt in TABLE_I
            )
            rows.append(
                f'<tr class="pooled"><td>pooled</td><td>{esc(policy)}</td>'
                f'<td class="num">{summary["episodes"]}</td>{cells}</tr>'
            )
        thumbs = []
        for run in e.runs:
            if run.content_hash not in mine:
                continue
            eps = [x for x in run.episodes if x.scene is not None]
            order = sorted(eps, key=lambda x: (_OUTCOME_ORDER.get(x.event, 1), x.seed or 0))
            shown = order[:MAX_THUMBNAILS]
            failed = sum(x.failed for x in eps)
            figs = "".join(
                f'<figure class="thumb">'
                f"{scene_svg(x.scene, width=138, label=f'seed {x.seed}: {x.event}')}"
                f'<figcaption class="{"fail" if x.failed else ""}">seed {x.seed}: '
                f"{esc(x.event or 'unfinished')}</figcaption></figure>"
                for x in shown
            )
            thumbs.append(
                f"<h4>{esc(run.scenario)}: {esc(run.policy)}</h4>"
                f'<p class="note">{len(shown)} of {len(run.episodes)} episodes shown, failures '
                f"first ({failed} failed).</p>"
                f'<div class="thumbs">{figs}</div>'
            )
        return (
            f'<section class="eval" id="eval{k}"><h2>Simulation: {esc(e.what)}</h2>'
            f"<p>{esc(e.path)}: backend {esc(e.backend)}, episode k uses seed "
            f"{e.seed if e.seed is not None else '?'} + k. Rates are percent of episodes with "
            "a 95% Wilson interval. Rows of the checked tree are highlighted.</p>"
            f'<div class="scroll"><table class="tab1"><thead><tr><th>world</th><th>policy</th>'
            f"<th>episodes</th>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table></div>"
            f"{_THUMB_LEGEND}{''.join(thumbs)}</section>"
        )

    # ------------------------------------------------------------------ JS-off search

    def leaf_index(self) -> str:
        parts = []
        for ti, t in enumerate(self.report.trees):
            for si, r in enumerate(t.results):
                if not r.violations:
                    continue
                links = " ".join(
                    f'<a href="#t{ti}s{si}l{v.leaf}">{v.leaf}</a>'
                    for v in sorted(r.violations, key=lambda v: v.leaf)
                )
                parts.append(f"<dt>{esc(t.path or '')}: {esc(r.name)}</dt><dd>{links}</dd>")
        return (
            '<section id="leaf-index"><h2>Leaf index</h2><p>Every violating leaf, by spec '
            f"(works without JavaScript).</p><dl>{''.join(parts)}</dl></section>"
        )


# ----------------------------------------------------------------------------- helpers

_OUTCOME_ORDER = {"collision": 0, "goal": 2}


def _index(schema, name):
    try:
        return schema.feature_index(name)
    except KeyError:
        return None


def _clip(text: str, n: int = 600) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def _versions(report) -> dict:
    v = getattr(report, "versions", None)
    return v if isinstance(v, dict) else {}


def _verdict_class(v: str) -> str:
    return {"certified": "ok", "violated": "bad"}.get(v, "warn")


_HOW_TO_READ = (
    '<details class="howto"><summary>How to read a violation</summary><p>A violation is a '
    "leaf of the tree that some state of the schema's domain reaches, on which the spec's "
    "condition holds, and whose action the spec forbids. The <b>witness</b> is one such "
    "state, replayed through the tree before it was reported. It is drawn as the robot's "
    "polar occupancy grid, one picture per frame (t is now, t-1 and t-2 the two steps "
    "before): the robot sits at the centre facing up, rings are distance bands (their edges "
    "in metres on the right), sectors are bearing bands (+ is left). The star is the goal "
    "(at the rim when it is farther than the grid reaches).</p></details>"
)

_GRID_LEGEND = (
    '<p class="legend">In the grids (robot in blue at the centre, facing up; one grid per '
    "frame, t now): "
    '<span class="sw occ"></span>occupied '
    '<span class="sw mov"></span>moving (differs from the frame before it) '
    '<span class="sw need1"></span>the leaf requires occupied '
    '<span class="sw need0"></span>the leaf requires free '
    '<span class="sw goal"></span>goal</p>'
)


def _scene_legend(scene, forbidden_steps) -> str:
    """A legend entry for every kind of marker the scene draws (and none it does not)."""
    items = []
    if len(scene.boxes) or len(scene.circles):
        items.append(("obst", "obstacle"))
    if scene.footprint is not None:
        items.append(("fp", "robot footprint and heading, every step"))
        if forbidden_steps:
            items.append(("fp-bad", "step with the forbidden action"))
    items += [("start", "start"), ("goal", "goal")]
    if scene.pedestrians.size:
        items.append(("ped", "pedestrian (track)"))
    if scene.event == "collision":
        items.append(("hit", "collision"))
    spans = " ".join(f'<span class="sw {c}"></span>{t}' for c, t in items)
    return f'<p class="legend">{spans}</p>'


_THUMB_LEGEND = (
    '<p class="legend"><span class="sw ev-goal"></span>reached the goal '
    '<span class="sw ev-collision"></span>collision '
    '<span class="sw ev-timeout"></span>timeout <span class="sw obst"></span>obstacle '
    '<span class="sw ped"></span>pedestrian <span class="sw start"></span>start '
    '<span class="sw goal"></span>goal</p>'
)

_CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;
max-width:1200px;padding:0 16px 40px;color:#1b1b1f}
h1{font-size:22px;margin:16px 0 4px}h2{font-size:19px;border-bottom:2px solid #ccd;
margin-top:28px}h3{font-size:16px;margin:18px 0 4px}h4{margin:0 0 6px;font-size:14px}
code,pre{font:12px ui-monospace,Menlo,Consolas,monospace}pre.desc{white-space:pre-wrap;
background:#f6f6f8;padding:6px;margin:4px 0}
table{border-collapse:collapse}td,th{padding:2px 8px;border-bottom:1px solid #e3e3e8;
text-align:left;vertical-align:top}.num{text-align:right;font-variant-numeric:tabular-nums}
.badge{padding:1px 7px;border-radius:9px;font-weight:600;font-size:12px}
.badge.ok{background:#d6f5dd;color:#125c25}.badge.bad{background:#fbd9d9;color:#8a1212}
.badge.warn{background:#fdf0c8;color:#6a4b00}.warn{color:#6a4b00}
#filters{position:sticky;top:0;background:#fff;z-index:2;border-bottom:1px solid #ccd;
padding:4px 0}#filters form{display:flex;flex-wrap:wrap;gap:6px 14px;align-items:center}
fieldset{border:1px solid #dde;padding:2px 8px;margin:0}legend{font-size:12px;color:#555}
fieldset label{margin-right:8px;white-space:nowrap}.count{color:#777}#shown{margin:0;
font-weight:600}
.viol{border:1px solid #d5d5de;border-left:5px solid #c33;border-radius:6px;padding:8px 10px;
margin:10px 0;background:#fff;content-visibility:auto;contain-intrinsic-size:auto 340px}
.viol:target{box-shadow:0 0 0 3px #f9b}
.cols{display:flex;flex-wrap:wrap;gap:12px}.frames{display:flex;flex-wrap:wrap;gap:4px;
max-width:670px}.facts{flex:1;min-width:300px}.h{margin:6px 0 2px;font-weight:600}
ul.rules{margin:2px 0;padding-left:18px;font:12px ui-monospace,Menlo,monospace}
.act{display:inline-block;border:1px solid #bbb;border-radius:4px;padding:0 6px;margin:1px;
font-size:12px}.act.bad{border-color:#c33;color:#a11;background:#fff0f0}.act.ok{color:#275}
.act.pick{font-weight:700;outline:2px solid #1b1b1f}
svg.grid{width:216px;height:209px}svg.grid .bgc{fill:#fff;stroke:#b9bcc8;stroke-width:.6}
svg.grid .occ{fill:#34363f;stroke:#34363f;stroke-width:.6}
svg.grid .mov{fill:none;stroke:#f08c00;stroke-width:2.6;stroke-dasharray:3 2}
svg.grid .need1{fill:none;stroke:#000;stroke-width:1.8}svg.grid .need0{fill:none;
stroke:#1f9d55;stroke-width:1.8}svg.grid .fname{font-size:13px;font-weight:700}
.goal{fill:#1f9d55;stroke:#0b4d26;stroke-width:.6}svg.grid .goal-ray{stroke:#1f9d55;
stroke-dasharray:2 2}
svg.scene{border:1px solid #ccd;background:#fff}svg.scene .bg{fill:#fafafa}
svg.scene .obst{fill:#5a5d66}svg.scene .goal{stroke-width:0}
svg.scene .path{fill:none;stroke-linejoin:round}.ev-goal{stroke:#2f6fd0}
.ev-collision{stroke:#d62828}.ev-timeout{stroke:#888}.ev-other{stroke:#222}
svg.scene .fp{fill:rgba(47,111,208,.10);stroke:#2f6fd0}svg.scene .fp-bad{fill:rgba(214,40,40,.25);
stroke:#d62828}svg.scene .hd{stroke:#2f6fd0}svg.scene .hd-bad{stroke:#d62828}
svg.scene .start{fill:#111}svg.scene .ped{fill:#f08c00;opacity:.8}svg.scene .ped-track{fill:none;
stroke:#f08c00;opacity:.6}svg.scene .hit{fill:none;stroke:#d62828}
.legend{font-size:12px;color:#333}.sw{display:inline-block;width:12px;height:12px;
vertical-align:-2px;margin:0 3px 0 8px;border:1px solid #999;border-radius:2px}
.sw.occ{background:#34363f}.sw.mov{border:2px dashed #f08c00}.sw.need1{border:2px solid #000}
.sw.need0{border:2px solid #1f9d55}.sw.goal{background:#1f9d55;clip-path:polygon(50% 0,61% 35%,
98% 35%,68% 57%,79% 91%,50% 70%,21% 91%,32% 57%,2% 35%,39% 35%)}.sw.obst{background:#5a5d66}
.sw.fp{background:rgba(47,111,208,.15);border-color:#2f6fd0}.sw.fp-bad{background:
rgba(214,40,40,.3);border-color:#d62828}.sw.start{background:#111;border-radius:50%}
.sw.ped{background:#f08c00;border-radius:50%}.sw.hit{border:2px solid #d62828;border-radius:50%}
.sw.ev-goal{background:#2f6fd0}.sw.ev-collision{background:#d62828}.sw.ev-timeout{background:#888}
ul.tv,ul.tv ul{list-style:none;margin:0;padding-left:16px;font:12px ui-monospace,Menlo,monospace}
ul.tv li{border-left:1px solid #ccd;padding-left:8px}ul.tv i{color:#777}
ul.tv .c{color:#777;font-style:italic}ul.tv .focus{background:#fde2e2}
.replay{margin-top:8px;border-top:1px dashed #ccd;padding-top:6px}
.thumbs{display:flex;flex-wrap:wrap;gap:6px}.thumb{margin:0;font-size:11px}
figcaption.fail{color:#a11;font-weight:600}.note{color:#555;margin:2px 0}
table.tab1{font-size:12px}table.tab1 td{white-space:nowrap}tr.ours{background:#eef4ff}tr.pooled{font-weight:600}.scroll{overflow-x:auto}
#leaf-index dd{margin:0 0 8px 12px}#leaf-index a{margin-right:6px}
.prov table{font-size:12px}.prov td{max-width:900px;overflow-wrap:anywhere}
"""

_JS = """
(function(){
  var cards = Array.prototype.slice.call(document.querySelectorAll('.viol'));
  var search = document.getElementById('leaf-search');
  var shown = document.getElementById('shown');
  function wanted(){
    var ids = (search.value.match(/\\d+/g) || []);
    return ids.length ? new Set(ids) : null;
  }
  function update(){
    var ids = wanted(), n = 0;
    // Write every card first, then read: one layout, not one per card.
    cards.forEach(function(c){
      c.hidden = ids !== null && !ids.has(c.getAttribute('data-leaf'));
    });
    cards.forEach(function(c){ if (c.getClientRects().length) n++; });
    shown.textContent = n + ' of ' + cards.length + ' violations shown';
  }
  search.addEventListener('input', update);
  search.form.addEventListener('submit', function(e){ e.preventDefault(); });
  document.getElementById('filters').addEventListener('change', update);
  update();
})();
"""
