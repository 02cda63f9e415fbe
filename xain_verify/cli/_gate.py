"""What ``check``, ``fix`` and ``verify-certificate`` gate on: the project configuration,
the spec selection and (``check``) the tree files. Options are parsed here; the choice
itself is :func:`xain_verify.verify.select_specs` and :mod:`xain_verify.config`."""

from __future__ import annotations

import sys
from pathlib import Path

from .._io import printable
from ..exceptions import InputError


def add_config_options(p) -> None:
    """``--config FILE`` / ``--no-config``: override the search for the project configuration."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="the project configuration (xain-verify.toml, or a pyproject.toml with "
        "[tool.xain-verify]); default: found from the current folder upwards",
    )
    g.add_argument("--no-config", action="store_true", help="read no project configuration")


def project_config(args):
    """The configuration ``args`` asks for (the empty one with ``--no-config`` or none found)."""
    from ..config import find_config, load_config

    if getattr(args, "no_config", False):
        return load_config(None)
    if getattr(args, "config", None) is not None:
        return load_config(args.config)
    return load_config(find_config())


def add_spec_options(p) -> None:
    """``--spec``, ``--only-spec``, ``--param`` and ``-s/--schema``: how ``check`` and ``fix``
    choose specs."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--spec",
        action="append",
        default=None,
        metavar="NAME|FILE",
        help="also check this spec (a shipped name or a spec file; repeatable): added to the "
        "shipped specs for the tree's schema and the configured ones",
    )
    g.add_argument(
        "--only-spec",
        action="append",
        default=None,
        metavar="NAME|FILE",
        help="check exactly these specs (repeatable), not the shipped or configured ones; the "
        "report and certificate say which shipped specs were NOT checked",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="SPEC.NAME=VALUE",
        help="override a spec parameter, e.g. freezing.m_A=2 or collision.C_F=[3,4,5] "
        "(over the configured [parameters])",
    )
    p.add_argument(
        "-s",
        "--schema",
        metavar="NAME|FILE",
        help="schema for trees made over a schema file that is not shipped",
    )
    add_config_options(p)


def parse_params(items: list[str]) -> tuple[dict[str, str], dict[str, str]]:
    """``--param`` items as ``{"SPEC.NAME": "VALUE"}``, and each key's item as written."""
    params, written = {}, {}
    for item in items:
        key, eq, value = item.partition("=")
        spec, dot, name = key.strip().partition(".")
        if not eq or not dot or not spec or not name or not value.strip():
            raise InputError(
                "expected SPEC.NAME=VALUE",
                where=f"--param {item}",
                fix="e.g. --param freezing.m_A=2",
            )
        key = f"{spec.strip()}.{name.strip()}"
        params[key], written[key] = value.strip(), item
    return params, written


class Specs:
    """A run's spec selection, its parameters, and where each parameter was written."""

    def __init__(self, args, cfg, schema_names) -> None:
        from ..verify import select_specs

        self.cfg = cfg
        self.selection = select_specs(add=args.spec, configured=cfg.specs, only=args.only_spec)
        given, self._written = parse_params(args.param)
        self.params = self.selection.parameters(cfg.parameters, given, schema_names)

    def files(self) -> list[Path]:
        """Every spec file the run reads: outputs must not overwrite them."""
        from ..verify import specs_dir

        return [*sorted(specs_dir().glob("*.toml")), *(Path(s.path) for s in self.selection.added)]

    def error(self, exc) -> InputError:
        """A :class:`ParameterError` placed where its override was written."""
        if exc.key in self._written:
            return InputError(exc.problem, where=f"--param {self._written[exc.key]}", fix=exc.fix)
        place = self.cfg.parameter_places.get(exc.key, f'parameters."{exc.key}"')
        return InputError(exc.problem, path=self.cfg.path, where=place, fix=exc.fix)


def tree_files(args, cfg) -> list[Path]:
    """``check``'s trees: the TREE arguments; with ``--select`` only those that are tree
    files (by content, or a configured glob); with none, every file the configured
    ``[[trees]]`` globs match. Skipped files are named on stderr, never passed over quietly."""
    from ..config import is_tree_file

    if not args.trees:
        if args.select:
            return []
        if not cfg.trees:
            raise InputError(
                "no TREE given, and no [[trees]] globs configured",
                fix=f"name tree files, or add [[trees]] glob = ... to the configuration "
                f"({cfg.where})",
            )
        found = cfg.tree_files()
        if not found:
            globs = ", ".join(g.glob for g in cfg.trees)
            raise InputError(
                f"the configured [[trees]] globs ({globs}) match no file under {cfg.root}",
                path=cfg.path,
                fix="fix the globs, or name the tree files",
            )
        return found
    if not args.select:
        return list(args.trees)
    kept = [p for p in args.trees if cfg.tree_glob(p) is not None or is_tree_file(p)]
    skipped = [p for p in args.trees if p not in kept]
    gating = {Path(f).resolve() for f in (*cfg.specs, cfg.path) if f is not None}
    changed = [p for p in skipped if Path(p).resolve() in gating]
    if changed:  # the configuration or a configured spec changed: every configured tree
        print(
            printable(f"xain-verify check: {changed[0]} changed: checking every configured tree"),
            file=sys.stderr,
        )
        skipped = [p for p in skipped if p not in changed]
        kept += [p for p in cfg.tree_files() if p.resolve() not in {k.resolve() for k in kept}]
    if skipped:
        names = ", ".join(str(p) for p in skipped[:5]) + (" ..." if len(skipped) > 5 else "")
        print(
            printable(
                f"xain-verify check: {len(skipped)} of {len(args.trees)} file(s) are not tree "
                f'files (no "format": "xain-tree", no configured glob), not checked: {names}'
            ),
            file=sys.stderr,
        )
    return kept


def tree_schema(args, cfg, path):
    """``-s`` if given, else the schema of the configured glob ``path`` matches."""
    return args.schema if args.schema is not None else cfg.schema_for(path)


def add_deployment_options(p, *, env_config: bool = True) -> None:
    """``--certificate CERT`` [``--env-config FILE``] ``--strict``: is the env a run uses
    inside the domain assumptions a tree was certified under?"""
    p.add_argument(
        "--certificate",
        type=Path,
        metavar="CERT",
        help="the certificate of the tree(s): warn when the env's configuration lies "
        "outside a domain assumption it records (--strict: refuse, exit 2)",
    )
    if env_config:
        p.add_argument(
            "--env-config",
            type=Path,
            metavar="FILE",
            help="a TOML table of env keyword arguments (goal_tolerance = 0.1) to run with",
        )
    p.add_argument(
        "--strict",
        action="store_true",
        help="with --certificate: refuse an env the certificate does not cover",
    )


#: Env arguments a run sets itself (its own options), never from ``--env-config``.
_NOT_CONFIG = ("self", "backend", "action_set", "collision", "render_mode")


def env_config(args, env_cls) -> tuple[dict, dict]:
    """The env's configuration for this run (its defaults, then ``--env-config``'s keys,
    each a keyword argument of the env), and the keys ``--env-config`` gave."""
    import inspect

    from .._io import read_toml

    params = inspect.signature(env_cls).parameters
    config = {
        k: p.default
        for k, p in params.items()
        if p.default is not inspect.Parameter.empty and isinstance(p.default, (int, float))
    }
    path = getattr(args, "env_config", None)
    if path is None:
        return config, {}
    data, _ = read_toml(path, kind="env configuration")
    for key, value in data.items():
        if key not in params or key in _NOT_CONFIG or key == env_cls.world_key:
            raise InputError(
                f"{key!r} is not a configuration of {env_cls.__name__}",
                path=path,
                where=key,
                fix=f"use one of {', '.join(sorted(config))}",
            )
        if isinstance(value, (dict, list)):
            raise InputError("expected a number, string or boolean", path=path, where=key)
        config[key] = value
    return config, {k: config[k] for k in data}


def check_deployment(args, config: dict) -> None:
    """Warn (``--strict``: refuse) when ``--certificate`` does not cover ``config``."""
    if getattr(args, "certificate", None) is None:
        return
    from ..verify import env_coverage, load_certificate

    outside = env_coverage(load_certificate(args.certificate), config)
    for line in outside:
        if args.strict:
            raise InputError(
                f"the certificate does not cover this env: {line}",
                path=args.certificate,
                fix="run in an env the certificate covers, or certify for this one",
            )
        print(printable(f"warning: certificate {args.certificate}: {line}"), file=sys.stderr)
