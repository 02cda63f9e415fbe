"""K-step specs: the tree unrolled over K steps of a still world (``check --horizon K``).

A *K-step spec* is a spec file with a ``[horizon]`` table. A tree violates
it when some trace ``s_0 .. s_{K-1}`` of the tree in a still world has

- ``condition`` (and ``assume``) true at ``s_0``,
- ``assume`` and ``[horizon] during`` (optional) true at every ``s_i``,
- the tree's action ``a_i`` at every ``s_i`` in ``forbidden``, and
- with ``[horizon] net_turn_max_deg = D``: the net turn ``sum(w(a_i)) * dt``
  within ``D`` degrees of a whole number of turns (the trace returns to its
  start heading).

The motion model (``_Motion``): the next state is a sound over-approximation
of what the env observes after the action in a world where nothing moves.

- ``prev_action`` of ``s_{i+1}`` is ``a_i``; grid frame ``t-j`` of ``s_{i+1}``
  is frame ``t-j+1`` of ``s_i`` (the env's frame queue), exactly.
- ``goal_dist``: equal after a turn on the spot (the centre does not move),
  within the chord ``|p|`` of the arc otherwise (the triangle inequality; the
  clip at ``d_max`` is 1-Lipschitz). ``goal_bearing``: ``wrap(b - w dt)``
  within ``EPS_RAD`` after a turn on the spot (float32 rounding), unknown
  after a move. Any other feature: unknown at every step after the first.
- Frame ``t`` of ``s_{i+1}``: each cell is either *unknown* or bounded by an OR
  of cells of frame ``t`` of ``s_i`` (its *support*): it can be occupied only
  if one of them was. The new cell's region (its ring and sector, in the new
  pose) is mapped into the old pose: a turn by ``dtheta`` shifts its sector by
  ``dtheta``; a move by chord ``p`` widens its ring by ``|p|`` and its sector by
  ``asin(|p| / ring's inner edge)``. The support is every old cell that region
  meets, widened by ``RESOLUTION_DEG`` and one ring on each side, and (after a
  move, which changes the viewpoint) every cell nearer than those in their
  sectors (an obstacle behind an occupied cell is hidden at ``t``). The cell is
  unknown when the region leaves the old field of view, reaches past the last
  ring edge (a hit there may come from beyond the lidar's range), or, after a
  move, when the chord reaches the ring's inner edge.

Soundness rests on one stated assumption, *the beams resolve the world*:
whatever a beam hits at ``t+1``, a beam of ``t`` within ``RESOLUTION_DEG`` (1
degree, two beam spacings of the 512-beam lidar) hit in the same ring or an
adjacent one, and nothing lies within the first ring edge (inside the
robot). It holds for obstacles wider than about two beam spacings (7 cm at
4 m; the replay's 2 cm pillars are 1.1 degrees wide at 2 m) away from grazing
incidence. Under it, every trace of the env in a still world is a trace of
the model, so "certified" (the unrolled query UNSAT) is sound; a witness is a
trace of the model, which :func:`xain_verify.simtest.replay` may or may not
realise (a test replays one).

The query is one z3 problem: per step a copy of the tree as a nested
if-then-else over that step's features (grid cells are shared between the
steps whose frames coincide), the domain, the conditions, the motion
relation and the forbidden actions. Real features are kept off the float32
gaps at every threshold and condition constant (``x <= f or x >= next(f)``),
so rounding a model's value to the nearest float32 keeps every comparison;
every witness is then replayed: each step through the tree's ``predict``
(float32), the conditions evaluated exactly, the motion relation and the net
turn re-checked in numpy. A mismatch raises :class:`InternalCheckError`.

Witness traces are enumerated one action sequence at a time (the found
sequence is blocked and z3 asked again), up to ``max_traces``. Each is first
sought with the frames before ``s_0`` also following the motion model (a
world that was still before, which ``replay`` can build more often), then
without.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from fractions import Fraction
from pathlib import Path

import numpy as np

from .. import _float32
from .._io import read_toml, resolve_data_file
from .._limits import MAX_HORIZON
from ..exceptions import InputError, InternalCheckError, ParameterError
from . import lang
from ._engine import domain_bounds
from ._spec import Spec, _make_locate, load_spec, specs_dir

__all__ = [
    "EPS_RAD",
    "RESOLUTION_DEG",
    "HorizonReport",
    "HorizonResult",
    "HorizonSpec",
    "Trace",
    "check_horizon",
    "horizon_specs_dir",
    "load_horizon_spec",
]

#: The angle within which a beam of ``t`` saw whatever a beam of ``t+1`` hits (the
#: model's resolution assumption; the lidar's beams are 0.47 degrees apart).
RESOLUTION_DEG = 1.0
#: Tolerance of the bearing after a turn on the spot: the env computes it in float64 and
#: rounds each observation to float32, half an ulp (at most 1.2e-7 rad below pi) each.
EPS_RAD = 5e-7
#: The witness preference's cap on occupied cells at the first step (fewer pillars to place).
FEW_CELLS = 6
#: How far the preferred witness keeps real features from thresholds (rad or m).
ROBUST_MARGIN = 1e-4
#: Radius of the smallest obstacle a witness preference allows for (``replay``'s pillars).
PILLAR_M = 0.02
_HORIZON_KEYS = {"during", "net_turn_max_deg"}
#: The features the motion model knows by name (any other is unknown after step 0).
_GOAL_DIST, _GOAL_BEARING, _PREV = "goal_dist", "goal_bearing", "prev_action"


def horizon_specs_dir() -> Path:
    """The shipped K-step specs (``specs/horizon/``): not in ``check``'s default set."""
    return specs_dir() / "horizon"


@dataclass(frozen=True)
class HorizonSpec:
    """A K-step spec: a loaded spec file with a ``[horizon]`` table (see the module).

    Attributes
    ----------
    spec : Spec
        ``condition`` (at the first step), ``forbidden`` (every step's action),
        ``assume`` (every step), parameters, path and hash.
    net_turn_max_deg : float or None
    """

    spec: Spec
    net_turn_max_deg: float | None = None
    _during: tuple | None = field(repr=False, default=None)

    @property
    def name(self) -> str:
        return self.spec.name


def load_horizon_spec(name_or_path, *, params: dict | None = None) -> HorizonSpec:
    """Load a K-step spec by shipped name (in ``specs/horizon/``) or from a TOML file.

    Raises
    ------
    InputError
        As :func:`load_spec`, and for a file without a ``[horizon]`` table, an
        unknown key in it, or a ``net_turn_max_deg`` outside 0..180.
    """
    path = resolve_data_file(name_or_path, folder=horizon_specs_dir(), kind="K-step spec")
    spec = load_spec(path, params=params)
    table = spec.horizon
    if table is None:
        raise InputError(
            f"spec {spec.name!r} has no [horizon] table: it is a one-step spec",
            path=path,
            fix="check it without --horizon, or add a [horizon] table (specs/README.md)",
        )
    _, text = read_toml(path, kind="spec")
    unknown = sorted(set(table) - _HORIZON_KEYS)
    if unknown:
        raise InputError(
            f"unknown key {unknown[0]!r} in [horizon]",
            path=path,
            where=f"horizon.{unknown[0]}",
            fix=f"keys are {', '.join(sorted(_HORIZON_KEYS))}",
        )
    turn = table.get("net_turn_max_deg")
    if turn is not None:
        ok = isinstance(turn, (int, float)) and not isinstance(turn, bool)
        if not ok or not 0 <= turn <= 180:
            raise InputError(
                f"net_turn_max_deg must be a number of degrees in 0..180, got {turn!r}",
                path=path,
                where="horizon.net_turn_max_deg",
            )
        turn = float(turn)
    during = table.get("during")
    if during is not None:
        if not isinstance(during, str):
            raise InputError("'during' must be a string", path=path, where="horizon.during")
        during = lang.parse(during, path=path, locate=_make_locate(text, "during", during))
    return HorizonSpec(spec=spec, net_turn_max_deg=turn, _during=during)


# -------------------------------------------------------------------- the motion model


@dataclass(frozen=True)
class _Motion:
    """One action's effect on the next observation (see the module docstring)."""

    dtheta: float  # heading change (rad, + left)
    chord: float  # |p|, the distance the centre moves (m)
    support: tuple  # per cell of a frame (row * cols + col): None (unknown) or a tuple of cells


def _motion(schema, v: float, w: float) -> _Motion:
    dt = schema.robot.control_period_s
    dtheta = w * dt
    chord = abs(v) * dt if w == 0 else abs(2 * v / w * math.sin(w * dt / 2))
    grid = schema.grid
    if grid is None:
        return _Motion(dtheta, chord, ())
    rings = np.asarray(grid.row_edges_m, float)
    sectors = np.deg2rad(np.asarray(grid.col_edges_deg, float))
    m = math.radians(RESOLUTION_DEG)
    moved = chord > 0
    support = []
    for r in range(grid.rows):
        for c in range(grid.cols):
            support.append(_support(r, c, rings, sectors, dtheta, chord, m, moved, grid.cols))
    return _Motion(dtheta, chord, tuple(support))


def _support(r, c, rings, sectors, dtheta, chord, m, moved, cols):
    r_in, r_out = rings[r], rings[r + 1]
    if moved and chord >= r_in:
        return None
    spread = math.asin(chord / r_in) if moved else 0.0
    a_lo, a_hi = sectors[c] + dtheta - spread - m, sectors[c + 1] + dtheta + spread + m
    if a_lo < sectors[0] or a_hi > sectors[-1]:
        return None  # part of the region was out of view at t
    d_lo, d_hi = r_in - chord, r_out + chord
    if d_hi >= rings[-1] or r == len(rings) - 2:
        return None  # a hit there may come from beyond the lidar's range at t
    ring_ids = [k for k in range(len(rings) - 1) if rings[k] < d_hi and rings[k + 1] > d_lo]
    lo_ring = max(0, min(ring_ids) - 1)
    hi_ring = min(len(rings) - 2, max(ring_ids) + 1)
    cols_hit = [k for k in range(cols) if sectors[k] < a_hi and sectors[k + 1] > a_lo]
    first = 0 if moved else lo_ring  # a new viewpoint sees behind what was nearer
    return tuple(k * cols + j for k in range(first, hi_ring + 1) for j in cols_hit)


def _motions(schema) -> list[_Motion]:
    return [_motion(schema, a.v, a.w) for a in schema.actions]


# -------------------------------------------------------------------- results


@dataclass
class Trace:
    """A witness: K states (float32), the tree's action at each, replayed.

    ``leaves`` are the tree's leaves at each step; ``preference`` the witness
    preference it satisfies ("stood still before": every earlier frame equals
    frame t and ``prev_action`` is a stop; empty when none could hold).
    """

    states: np.ndarray
    actions: tuple
    leaves: tuple
    preference: str = ""

    def to_dict(self, schema) -> dict:
        g = schema.grid
        offset = g.offset if g is not None else schema.n_features
        size = g.size if g is not None else 0
        per = g.cells_per_frame if g is not None else 1
        out = []
        for x in self.states:
            feats = [float(v) for i, v in enumerate(x) if not offset <= i < offset + size]
            frames = []
            if g is not None:
                cells = x[offset : offset + size].reshape(len(g.frames), per)
                frames = [np.flatnonzero(f > 0.5).tolist() for f in cells]
            out.append({"features": feats, "grid": frames})
        return {"actions": list(self.actions), "leaves": list(self.leaves), "steps": out}


@dataclass
class HorizonResult:
    """One (tree, K-step spec) check: ``verdict`` is certified, violated or undecided."""

    name: str
    path: str
    steps: int
    verdict: str
    traces: list = field(default_factory=list)
    exhausted: bool = True
    reason: str = ""
    queries: int = 0
    time_s: float = 0.0

    def to_dict(self, schema) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "traces"}
        out["traces"] = [t.to_dict(schema) for t in self.traces]
        return out


@dataclass
class HorizonReport:
    """Every tree against every K-step spec; ``exit_code`` as ``check``'s."""

    trees: list  # (tree path, schema, [HorizonResult])
    time_s: float = 0.0

    @property
    def exit_code(self) -> int:
        verdicts = {r.verdict for _, _, rs in self.trees for r in rs}
        return 3 if "undecided" in verdicts else 1 if "violated" in verdicts else 0

    @property
    def verdict(self) -> str:
        return {0: "certified", 1: "violated", 3: "undecided"}[self.exit_code]

    def to_dict(self) -> dict:
        return {
            "format": "xain-horizon-report",
            "format_version": 1,
            "verdict": self.verdict,
            "exit_code": self.exit_code,
            "time_s": self.time_s,
            "trees": [
                {"path": p, "schema": s.name, "specs": [r.to_dict(s) for r in rs]}
                for p, s, rs in self.trees
            ],
        }

    def to_text(self, *, max_shown: int | None = 5) -> str:
        lines = []
        for path, schema, results in self.trees:
            lines.append(f"{path} (schema {schema.name})")
            for r in results:
                head = f"  {r.name} over {r.steps} steps: {r.verdict.upper()}"
                if r.verdict == "violated":
                    more = "" if r.exhausted else " (more may exist)"
                    head += f", {len(r.traces)} action sequence(s){more}"
                lines.append(f"{head}  [{r.queries} z3 queries, {r.time_s:.2f} s]")
                if r.reason:
                    lines.append(f"    {r.reason}")
                shown = r.traces if max_shown is None else r.traces[:max_shown]
                for t in shown:
                    still = f"; {t.preference}" if t.preference else ""
                    lines.append(
                        f"    {' -> '.join(t.actions)}  (leaves {', '.join(map(str, t.leaves))}"
                        f"{still})"
                    )
                    lines.append("      " + _describe(t.states[0], schema))
                if len(shown) < len(r.traces):
                    lines.append(f"    ... {len(r.traces) - len(shown)} more")
        lines.append(f"verdict: {self.verdict} (exit {self.exit_code}), {self.time_s:.2f} s")
        return "\n".join(lines) + "\n"


def _describe(x, schema) -> str:
    names = schema.feature_names
    g = schema.grid
    skip = range(g.offset, g.offset + g.size) if g is not None else range(0)
    parts = [f"{names[i]}={float(x[i]):.6g}" for i in range(len(names)) if i not in skip]
    if g is not None:
        t = x[g.offset : g.offset + g.cells_per_frame].reshape(g.rows, g.cols)
        occ = [f"r{r}c{c}" for r, c in zip(*np.nonzero(t > 0.5), strict=True)]
        parts.append("occupied at t: " + (" ".join(occ) if occ else "none"))
    return "s_0: " + ", ".join(parts)


# -------------------------------------------------------------------- the check


def check_horizon(
    trees,
    specs=None,
    *,
    steps: int,
    params: dict | None = None,
    timeout: float | None = 60.0,
    max_traces: int = 20,
    paths=None,
) -> HorizonReport:
    """Check trees against K-step specs over ``steps`` consecutive steps of a still world.

    Parameters
    ----------
    trees : TreePolicy or list of TreePolicy
    specs : HorizonSpec, str or a list of them, optional
        K-step specs, shipped names (``specs/horizon/``) or paths. Default:
        every shipped K-step spec that lists the tree's schema.
    steps : int
        K, in 1.. :data:`~xain_verify._limits.MAX_HORIZON`.
    params : dict, optional
        ``{"SPEC.NAME": value}`` overrides, as for :func:`check`.
    timeout : float or None, default=60.0
        z3 timeout per query (s); a timeout makes the spec undecided.
    max_traces : int, default=20
        Witness traces (distinct action sequences) enumerated per spec.
    paths : list of str, optional

    Returns
    -------
    HorizonReport

    Raises
    ------
    InputError
        A bad ``steps``; a spec without ``[horizon]`` or that does not bind; a
        schema without ``[robot]`` (the motion model needs the control period)
        or whose grid frames are not ``t, t-1, ...``.

    Examples
    --------
    A tree that always turns left never returns to its heading within 4
    steps (0.4 rad), so the shipped ``spin-back`` spec is certified:

    >>> from xain_verify import TreePolicy
    >>> from xain_verify.verify import check_horizon
    >>> tree = TreePolicy(schema="crowdnav", left=[-1], right=[-1], feature=[0],
    ...                   threshold=[0.0], action=[1])
    >>> check_horizon(tree, "spin-back", steps=4).verdict
    'certified'
    """
    from ..model import TreePolicy

    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= MAX_HORIZON:
        raise InputError(
            f"the horizon must be an integer in 1..{MAX_HORIZON}, got {steps!r}",
            where="--horizon",
            fix=f"pass --horizon K with 1 <= K <= {MAX_HORIZON} (_limits.MAX_HORIZON)",
        )
    if isinstance(trees, TreePolicy):
        trees = [trees]
    trees = list(trees)
    chosen = _choose(trees, specs, params or {})
    t0 = time.perf_counter()
    bound = {}
    for tree in trees:
        for s in chosen[tree.schema.name]:
            key = (tree.schema.hash, id(s))
            if key not in bound:
                bound[key] = _Bound(s, tree.schema)
    out = []
    for i, tree in enumerate(trees):
        path = str(paths[i]) if paths is not None else "<tree>"
        results = [
            _check_one(tree, bound[(tree.schema.hash, id(s))], steps, timeout, max_traces)
            for s in chosen[tree.schema.name]
        ]
        out.append((path, tree.schema, results))
    return HorizonReport(trees=out, time_s=time.perf_counter() - t0)


def _choose(trees, specs, params) -> dict:
    if specs is None:
        names = sorted(p.stem for p in horizon_specs_dir().glob("*.toml"))
        loaded = [load_horizon_spec(horizon_specs_dir() / f"{n}.toml") for n in names]
        out = {}
        for t in trees:
            found = [s for s in loaded if t.schema.name in s.spec.schemas]
            if not found:
                raise InputError(
                    f"no shipped K-step spec applies to schema {t.schema.name!r}",
                    fix="pass --spec FILE",
                )
            out[t.schema.name] = found
        loaded_all = [s for v in out.values() for s in v]
    else:
        if isinstance(specs, (str, HorizonSpec)) or hasattr(specs, "__fspath__"):
            specs = [specs]
        loaded_all = [s if isinstance(s, HorizonSpec) else load_horizon_spec(s) for s in specs]
        out = {t.schema.name: loaded_all for t in trees}
    if params:
        by_name = {s.name: s for s in loaded_all}
        per: dict[str, dict] = {}
        for key, value in params.items():
            spec, dot, name = str(key).partition(".")
            if not dot or spec not in by_name:
                raise ParameterError(
                    f"names spec {spec!r}, which is not being checked",
                    key=str(key),
                    value=value,
                    fix=f"specs being checked: {', '.join(sorted(by_name))}",
                )
            per.setdefault(spec, {})[name] = value
        again = {
            n: load_horizon_spec(by_name[n].spec.path, params={**by_name[n].spec.parameters, **p})
            for n, p in per.items()
        }
        out = {k: [again.get(s.name, s) for s in v] for k, v in out.items()}
    return out


class _Bound:
    """A K-step spec bound to a schema: the conditions as IR, the forbidden set, the motions."""

    def __init__(self, hspec: HorizonSpec, schema) -> None:
        spec = hspec.spec
        self.hspec, self.schema = hspec, schema
        b = spec.bind(schema)  # checks the schema list, names and types (located errors)
        self.start = b.condition  # assume and condition
        self.forbidden = sorted(b.forbidden)
        p = spec.parameters
        self.assume = (
            lang.bind(*spec._assume, schema, p, kind="condition") if spec._assume else None
        )
        self.during = (
            lang.bind(*hspec._during, schema, p, kind="condition") if hspec._during else None
        )
        if schema.robot is None:
            raise InputError(
                f"schema {schema.name!r} has no [robot] table: the K-step motion model needs "
                "its control period",
                path=spec.path,
                fix="add [robot] (length_m, width_m, control_period_s) to the schema",
            )
        g = schema.grid
        if g is not None and tuple(g.frames) != tuple(
            "t" if j == 0 else f"t-{j}" for j in range(len(g.frames))
        ):
            raise InputError(
                f"schema {schema.name!r}'s grid frames {list(g.frames)} are not t, t-1, ...: "
                "the motion model shifts them one step",
                path=spec.path,
                fix="name the frames t, t-1, t-2, ... (newest first)",
            )
        self.motions = _motions(schema)
        self.dt = schema.robot.control_period_s


def _check_one(tree, b: _Bound, steps, timeout, max_traces) -> HorizonResult:
    t0 = time.perf_counter()
    q = _Query(tree, b, steps, timeout)
    result = HorizonResult(name=b.hspec.name, path=str(b.hspec.spec.path), steps=steps, verdict="")
    while True:
        status, model, preference = q.next_trace()
        if status == "unknown":
            result.verdict, result.reason = "undecided", f"z3: {model}"
            result.exhausted = False
            break
        if status == "unsat":
            break
        trace = q.trace(model, preference)
        if trace is None:
            result.verdict = "undecided"
            result.reason = "a model did not round to a float32 trace on which the conditions hold"
            result.exhausted = False
            break
        result.traces.append(trace)
        q.block(trace)
        if len(result.traces) >= max_traces:
            result.exhausted = False
            break
    if not result.verdict:
        result.verdict = "violated" if result.traces else "certified"
    result.queries, result.time_s = q.queries, time.perf_counter() - t0
    return result


class _Query:
    """The unrolled z3 problem for one tree, one bound K-step spec and K."""

    def __init__(self, tree, b: _Bound, steps: int, timeout) -> None:
        import z3

        from ._smt import Vars, encode

        self.z3, self.tree, self.b, self.K = z3, tree, b, steps
        schema = self.schema = tree.schema
        g = schema.grid
        self.F = len(g.frames) if g is not None else 0
        n_cells = g.cells_per_frame if g is not None else 0
        # frame k of the timeline (k = -(F-1) .. K-1): the grid at step k's time t
        self.frames = {
            k: [z3.Bool(f"g{k}_{c}") for c in range(n_cells)] for k in range(-(self.F - 1), steps)
        }
        self.xs = []
        for i in range(steps):
            xs = Vars(schema, range(schema.n_features), prefix=f"s{i}_")
            for j in range(self.F):
                for c in range(n_cells):
                    xs.consts[g.offset + j * n_cells + c] = self.frames[i - j][c]
            self.xs.append(xs)
        self.solver = z3.Solver()
        if timeout is not None:
            self.solver.set("timeout", max(1, round(timeout * 1000)))
        self.queries = 0
        dlo, dhi = domain_bounds(schema)
        gaps = _gaps(tree, [c for c in (b.start, b.assume, b.during) if c is not None], schema)
        add = self.solver.add
        self.acts = [z3.Int(f"a{i}") for i in range(steps)]
        tree_expr = _tree_encoder(tree)
        for i, xs in enumerate(self.xs):
            for f in xs:
                if xs.kind[f] != "bool":
                    add(xs.ge(f, dlo[f]), xs.le(f, dhi[f]))
            for f, thresholds in gaps.items():
                x = xs.consts[f]
                for t in thresholds:
                    add(z3.Or(x <= _q(t), x >= _q(float(_float32.next_up(np.float32(t))))))
            add(self.acts[i] == tree_expr(xs))
            add(z3.Or([self.acts[i] == a for a in b.forbidden]))
            if b.assume is not None:
                add(encode(b.assume, xs))
            if b.during is not None:
                add(encode(b.during, xs))
        add(encode(b.start, self.xs[0]))
        for i in range(steps - 1):
            add(self._step(self.xs[i], self.xs[i + 1], self.acts[i], self.frames, i))
        if b.hspec.net_turn_max_deg is not None:
            add(self._net_turn())
        # Preferences for the witness, never restrictions (the verdict is the query
        # without them): the robot stood still before s_0 in a still world (every earlier
        # frame equals frame t, prev_action a stop), with few occupied cells at t first.
        # `replay` builds such scenes more often than arbitrary earlier frames.
        self.preferences = []
        stops = [a for a, m in enumerate(b.motions) if m.chord == 0 and m.dtheta == 0]
        if stops and _PREV in _names(schema):
            prev = self.xs[0].consts[schema.feature_index(_PREV)]
            still = [z3.Or([prev == a for a in stops])]
            for j in range(1, self.F):
                still += [a == c for a, c in zip(self.frames[-j], self.frames[0], strict=True)]
            few = [z3.BoolVal(True)]
            if n_cells:  # few obstacles, none in a ring the body sweeps turning on the spot
                robot = schema.robot
                radius = float(np.hypot(robot.length_m / 2, robot.width_m / 2))
                swept = [r for r in range(g.rows) if g.row_edges_m[r] < radius]
                few = [z3.AtMost(*self.frames[0], FEW_CELLS)]
                few += [
                    z3.Not(self.frames[0][r * g.cols + c]) for r in swept for c in range(g.cols)
                ]
            tight = [self._tight_step(i) for i in range(steps - 1)] if n_cells else []
            tight += self._plausible(0) if n_cells else []
            # Real features ROBUST_MARGIN away from every threshold, so the env's own
            # rounding (within EPS_RAD of the model) takes the same branches.
            tight += [
                z3.Or(x <= _q(t - ROBUST_MARGIN), x >= _q(t + ROBUST_MARGIN))
                for xs in self.xs
                for f, thresholds in gaps.items()
                for x in [xs.consts[f]]
                for t in thresholds
            ]
            self.preferences = [
                (
                    f"stood still before, turns seen as exact rotations, at most {FEW_CELLS} "
                    "cells occupied",
                    [*still, *tight, *few],  # few: nothing in the first ring a turn sweeps
                ),
                ("stood still before, turns seen as exact rotations", [*still, *tight]),
                (f"stood still before, at most {FEW_CELLS} cells occupied", [*still, *few]),
                ("stood still before", still),
            ]
        self.blocked = []

    def _grid_step(self, k, act, actions):
        """Frame k+1's cells bounded by frame k's under ``act`` (a z3 Int), one of ``actions``."""
        z3 = self.z3
        old, new = self.frames[k], self.frames[k + 1]
        parts = []
        ors: dict = {}  # actions of one speed share supports: one OR each
        for a in actions:
            m = self.b.motions[a]
            if not m.support:
                continue
            cells = []
            for c, sup in enumerate(m.support):
                if sup is None:
                    continue
                if sup not in ors:
                    ors[sup] = _or(z3, [old[s] for s in sup])
                cells.append(z3.Implies(new[c], ors[sup]))
            parts.append(z3.Implies(act == a, _and(z3, cells)))
        return _and(z3, parts)

    def _plausible(self, k):
        """A witness preference on frame ``k``: at most one lit cell per sector (no cell
        hidden behind a nearer one) and none in a first-ring cell the footprint fills."""
        z3, g, robot = self.z3, self.schema.grid, self.schema.robot
        cells = self.frames[k]
        out = [z3.AtMost(*[cells[r * g.cols + c] for r in range(g.rows)], 1) for c in range(g.cols)]
        half_l, half_w = robot.length_m / 2, robot.width_m / 2
        outer = g.row_edges_m[1]
        for c in range(g.cols):
            phi = np.deg2rad(np.linspace(g.col_edges_deg[c], g.col_edges_deg[c + 1], 50))
            with np.errstate(divide="ignore"):
                edge = np.minimum(half_l / np.abs(np.cos(phi)), half_w / np.abs(np.sin(phi)))
            if edge.max() > outer - 2 * PILLAR_M:  # no small obstacle fits between body and edge
                out.append(z3.Not(cells[c]))
        return out

    def _tight_step(self, i):
        """A witness preference: after a turn on the spot, an obstacle keeps its ring and
        moves by the turn (cells may only light where the turned sector meets a lit one,
        and a lit cell still in view lights a cell of its turned sector)."""
        z3, g = self.z3, self.schema.grid
        sectors = np.deg2rad(np.asarray(g.col_edges_deg, float))
        old, new = self.frames[i], self.frames[i + 1]
        parts = []
        for a in self.b.forbidden:
            m = self.b.motions[a]
            if m.chord != 0 or m.dtheta == 0:
                continue
            cells = []
            for r in range(g.rows):
                for c in range(g.cols):
                    lo, hi = sectors[c] + m.dtheta, sectors[c + 1] + m.dtheta
                    src = [k for k in range(g.cols) if sectors[k] < hi and sectors[k + 1] > lo]
                    cells.append(
                        z3.Implies(new[r * g.cols + c], _or(z3, [old[r * g.cols + k] for k in src]))
                    )
                    lo, hi = sectors[c] - m.dtheta, sectors[c + 1] - m.dtheta
                    if lo >= sectors[0] and hi <= sectors[-1]:
                        dst = [k for k in range(g.cols) if sectors[k] < hi and sectors[k + 1] > lo]
                        cells.append(
                            z3.Implies(
                                old[r * g.cols + c], _or(z3, [new[r * g.cols + k] for k in dst])
                            )
                        )
            parts.append(z3.Implies(self.acts[i] == a, _and(z3, cells)))
        return _and(z3, parts)

    def _step(self, xs, nxt, act, frames, i):
        z3, schema = self.z3, self.schema
        names = _names(schema)
        parts = [self._grid_step(i, act, self.b.forbidden)] if self.F else []
        eps = _q(EPS_RAD)
        two_pi = _q(2 * math.pi)
        for a in self.b.forbidden:  # the only actions a violating trace takes
            m = self.b.motions[a]
            rel = []
            if _PREV in names:
                rel.append(nxt.consts[schema.feature_index(_PREV)] == a)
            if _GOAL_DIST in names:
                d0 = xs.consts[schema.feature_index(_GOAL_DIST)]
                d1 = nxt.consts[schema.feature_index(_GOAL_DIST)]
                if m.chord == 0:
                    rel.append(d1 == d0)
                else:
                    c = _q(m.chord) + eps
                    rel.append(z3.And(d1 - d0 <= c, d0 - d1 <= c))
            if _GOAL_BEARING in names and m.chord == 0:
                b0 = xs.consts[schema.feature_index(_GOAL_BEARING)]
                b1 = nxt.consts[schema.feature_index(_GOAL_BEARING)]
                base = b0 - _q(m.dtheta)
                rel.append(
                    z3.Or(
                        [
                            z3.And(b1 - (base + k * two_pi) <= eps, (base + k * two_pi) - b1 <= eps)
                            for k in (-1, 0, 1)
                        ]
                    )
                )
            parts.append(z3.Implies(act == a, z3.And(rel) if rel else z3.BoolVal(True)))
        return z3.And(parts)

    def _net_turn(self):
        z3 = self.z3
        tol = _q(math.radians(self.b.hspec.net_turn_max_deg))
        total = z3.Sum(
            [
                z3.Sum([z3.If(act == a, _q(self.b.motions[a].dtheta), 0) for a in self.b.forbidden])
                for act in self.acts
            ]
        )
        most = sum(max(abs(self.b.motions[a].dtheta) for a in self.b.forbidden) for _ in self.acts)
        turns = range(-math.ceil(most / (2 * math.pi)) - 1, math.ceil(most / (2 * math.pi)) + 2)
        two_pi = _q(2 * math.pi)
        return z3.Or([z3.And(total - k * two_pi <= tol, k * two_pi - total <= tol) for k in turns])

    def _ask(self, extra):
        self.queries += 1
        r = self.solver.check(*extra)
        if r == self.z3.sat:
            return "sat", self.solver.model()
        if r == self.z3.unsat:
            return "unsat", None
        reason = self.solver.reason_unknown()
        if "interrupted" in reason:
            raise KeyboardInterrupt
        return "unknown", reason

    def next_trace(self):
        """``(status, model, preference)``: the next action sequence, preferences first."""
        status, model = self._ask([])
        if status != "sat":
            return status, model, ""
        for label, extra in self.preferences:
            self.solver.push()
            self.solver.add(*extra)
            try:
                pstatus, pmodel = self._ask([])
            finally:
                self.solver.pop()
            if pstatus == "sat":
                return "sat", pmodel, label
        return "sat", model, ""

    def block(self, trace: Trace) -> None:
        z3 = self.z3
        idx = [self.schema.action_index(a) for a in trace.actions]
        self.solver.add(z3.Not(z3.And([act == a for act, a in zip(self.acts, idx, strict=True)])))

    def trace(self, model, preference: str) -> Trace | None:
        """The model as float32 states, replayed; None if rounding broke a condition."""
        n = self.schema.n_features
        X = np.zeros((self.K, n), np.float64)
        dlo, _ = domain_bounds(self.schema)
        for i, xs in enumerate(self.xs):
            X[i] = dlo
            for f, v in xs.values(model).items():
                X[i, f] = float(v)
        X32 = X.astype(np.float32)  # nearest: the gaps keep every threshold's side
        acts = [model.eval(a, model_completion=True).as_long() for a in self.acts]
        leaves = self.tree.apply(X32)
        got = self.tree.action[leaves]
        if not np.array_equal(got, acts):
            raise InternalCheckError(
                f"K-step witness does not replay: the tree takes {got.tolist()}, z3 said {acts}"
            )
        b = self.b
        if not lang.evaluate(b.start, X32[0]):
            return None
        for c in (b.assume, b.during):
            if c is not None and not lang.evaluate_batch(c, X32).all():
                return None
        self._check_motion(X32, acts)
        names = self.schema.action_names
        return Trace(
            states=X32,
            actions=tuple(names[a] for a in acts),
            leaves=tuple(int(v) for v in leaves),
            preference=preference,
        )

    def _check_motion(self, X, acts) -> None:
        """The motion relation and the net turn, re-checked on the float32 trace."""
        schema, g = self.schema, self.schema.grid
        names = _names(schema)
        bad = []
        for i in range(self.K - 1):
            m, x0, x1 = self.b.motions[acts[i]], X[i], X[i + 1]
            if _PREV in names and x1[schema.feature_index(_PREV)] != acts[i]:
                bad.append(f"prev_action at step {i + 1}")
            if _GOAL_DIST in names:
                j = schema.feature_index(_GOAL_DIST)
                if abs(float(x1[j]) - float(x0[j])) > m.chord + EPS_RAD + 1e-6:
                    bad.append(f"goal_dist at step {i + 1}")
            if _GOAL_BEARING in names and m.chord == 0:
                j = schema.feature_index(_GOAL_BEARING)
                d = float(x1[j]) - (float(x0[j]) - m.dtheta)
                d = (d + math.pi) % (2 * math.pi) - math.pi
                if abs(d) > EPS_RAD + 1e-6:
                    bad.append(f"goal_bearing at step {i + 1}")
            if g is not None:
                n = g.cells_per_frame
                frames0 = x0[g.offset : g.offset + g.size].reshape(self.F, n)
                frames1 = x1[g.offset : g.offset + g.size].reshape(self.F, n)
                if self.F > 1 and not np.array_equal(frames1[1:], frames0[:-1]):
                    bad.append(f"frames at step {i + 1}")
                for c, sup in enumerate(m.support):
                    if sup is not None and frames1[0, c] > 0.5 and not frames0[0, list(sup)].any():
                        bad.append(f"cell {c} at step {i + 1}")
        if self.b.hspec.net_turn_max_deg is not None:
            total = sum(self.b.motions[a].dtheta for a in acts)
            off = abs((total + math.pi) % (2 * math.pi) - math.pi)
            if off > math.radians(self.b.hspec.net_turn_max_deg) + 1e-9:
                bad.append("net turn")
        if bad:
            raise InternalCheckError(f"K-step witness breaks the motion model: {', '.join(bad)}")


def _or(z3, items):
    """``z3.Or`` without its per-argument coercion (the query has thousands of them)."""
    if not items:
        return z3.BoolVal(False)
    ctx = items[0].ctx
    arr = (z3.Ast * len(items))(*[x.as_ast() for x in items])
    return z3.BoolRef(z3.Z3_mk_or(ctx.ref(), len(items), arr), ctx)


def _and(z3, items):
    if not items:
        return z3.BoolVal(True)
    ctx = items[0].ctx
    arr = (z3.Ast * len(items))(*[x.as_ast() for x in items])
    return z3.BoolRef(z3.Z3_mk_and(ctx.ref(), len(items), arr), ctx)


def _names(schema) -> set:
    return set(schema.feature_names)


def _q(x) -> object:
    """An exact z3 rational for a float or Fraction."""
    import z3

    return z3.RealVal(x if isinstance(x, Fraction) else Fraction(float(x)))


def _tree_encoder(tree):
    """``xs -> z3 Int``: the tree's action as a nested if-then-else over ``xs``."""
    import z3

    left, right, feat = tree.left, tree.right, tree.feature
    thr, action = tree.threshold32, tree.action
    order = np.arange(tree.node_count)[::-1]  # children before parents

    def encode(xs):
        expr = {}
        for n in order:
            if left[n] < 0:
                expr[n] = z3.IntVal(int(action[n]))
                continue
            f = int(feat[n])
            kind = xs.kind[f]
            t = float(thr[n])
            if kind == "int":
                test = xs.consts[f] <= math.floor(t)
            else:
                test = xs.le(f, t)
            expr[n] = z3.If(test, expr[int(left[n])], expr[int(right[n])])
            del expr[int(left[n])], expr[int(right[n])]
        return expr[0]

    return encode


def _gaps(tree, conditions, schema) -> dict:
    """Per real feature, the float32 values ``f`` with a gap ``(f, next(f))`` to avoid:
    every threshold the tree compares it with, and every constant of the conditions."""
    real = {i for i, f in enumerate(schema.features) if f.kind == "real"}
    out: dict[int, set] = {i: set() for i in real}
    inner = ~tree.is_leaf
    for f, t in zip(tree.feature[inner], tree.threshold32[inner], strict=True):
        if int(f) in real and np.isfinite(t):
            out[int(f)].add(float(t))
    for c in conditions:
        used = [int(v) for v in lang.variables(c) if int(v) in real]
        for const in _constants(c):
            f32 = float(_float32.floor(const))
            if np.isfinite(f32):
                for v in used:
                    out[v].add(f32)
                    out[v].add(float(_float32.next_down(np.float32(f32))))
    return {k: sorted(v) for k, v in out.items() if v}


def _constants(node) -> list:
    """Every rational constant in an IR tree (the dataclass nodes of :mod:`.lang`)."""
    out = []
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, lang.Const):
            out.append(n.value)
        elif isinstance(n, (list, tuple)):
            stack.extend(n)
        elif hasattr(n, "__dataclass_fields__"):
            stack.extend(getattr(n, f) for f in n.__dataclass_fields__)
    return out
