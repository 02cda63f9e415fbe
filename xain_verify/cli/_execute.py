"""The executor options every rollout command shares: ``--executor``, ``--jobs``, ...

:func:`executor_options` adds them to a parser; :func:`executor_from` builds
the :class:`~xain_verify.execute.Executor` they ask for, and
:func:`journal_path` says where a command's batches are journaled for
``--resume``. One helper, so that ``eval``, ``table``, ``simtest``, ``replay
--all`` and ``fix --eval`` spell and check them the same way.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .._limits import MAX_JOBS
from ..exceptions import InputError

__all__ = ["execution", "executor_from", "executor_options", "journal_path"]


def executor_options(p, *, resume: bool = True) -> None:
    """Add ``--executor``, ``--ray-address``, ``--jobs``, ``--log`` (and ``--resume``) to ``p``."""
    from . import int_option

    g = p.add_argument_group(
        "where episodes run (xain_verify.execute; results are the same on every executor)"
    )
    g.add_argument(
        "--executor",
        choices=["local", "ray"],
        default="local",
        help="local: this process or --jobs processes (default); ray: Ray tasks on the "
        "cluster at --ray-address or RAY_ADDRESS, else a Ray started here "
        "(needs `xain-verify[ray]`)",
    )
    g.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="a Ray cluster's HOST:PORT, ray://HOST:PORT or auto (default: RAY_ADDRESS)",
    )
    g.add_argument(
        "--jobs",
        metavar="J",
        type=int_option(low=1, high=MAX_JOBS),
        default=None,
        help="local worker processes (default 1); with --executor ray and no cluster, "
        "the CPUs of the Ray started here",
    )
    g.add_argument(
        "--log",
        metavar="FILE",
        help="append one JSON line per finished batch to FILE ('-': stderr)",
    )
    if resume:
        g.add_argument(
            "--resume",
            action="store_true",
            help="skip the batches an interrupted run of the same command already "
            "wrote to its journal (next to the output)",
        )


def executor_from(args, *, progress: bool | None = None):
    """The :class:`~xain_verify.execute.Executor` of parsed executor options.

    The address comes from ``--ray-address``, else ``RAY_ADDRESS``; either
    without ``--executor ray`` is an error only for ``--ray-address`` (an
    environment variable set for other tools is left alone).
    """
    from ..execute import Executor

    if args.ray_address is not None and args.executor != "ray":
        raise InputError("--ray-address needs --executor ray", fix="add --executor ray")
    log = None
    if args.log == "-":

        def log(line):
            print(line, file=sys.stderr, flush=True)

    elif args.log is not None:
        stream = Path(args.log).open("a", encoding="utf-8")

        def log(line):
            stream.write(line + "\n")
            stream.flush()

    return Executor(
        args.executor,
        jobs=args.jobs,
        address=args.ray_address or (os.environ.get("RAY_ADDRESS") or None)
        if args.executor == "ray"
        else None,
        progress=progress,
        log=log,
    )


def journal_path(args, output: Path | None, *, option: str) -> Path | None:
    """Where the batches of a run writing ``output`` are journaled: ``OUTPUT.batches.jsonl``
    for a file, ``OUTPUT/batches.jsonl`` for a folder; None without an output.

    ``--resume`` without an output is refused: there is nothing to resume from.
    """
    if output is None:
        if getattr(args, "resume", False):
            raise InputError(
                f"--resume needs {option}", fix=f"give {option}: the journal lives there"
            )
        return None
    output = Path(output)
    if output.is_dir() or not output.suffix:
        return output / "batches.jsonl"
    return output.with_name(output.name + ".batches.jsonl")


def execution(args, executor, output: Path | None, *, option: str) -> dict:
    """The keyword arguments a library run takes from the executor options: the executor,
    the journal next to ``output`` (:func:`journal_path`) and ``--resume``."""
    return dict(
        executor=executor, journal=journal_path(args, output, option=option), resume=args.resume
    )
