"""The ``twolip`` command line. Bad arguments and bad files exit with status 2 and one message;
anything else is a bug and says so (see :func:`main`)."""

from __future__ import annotations

import argparse
import atexit
import os
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from twolip import __version__, safe_io
from twolip.bounds import BOUNDS, argparse_type
from twolip.cli.common import (
    SCALE_HELP,
    DefaultsHelpFormatter,
    add_verbosity_options,
    gen_seed,
    out_path,
    scale,
    seed,
    task,
    workers,
)
from twolip.cli.games import (
    add_start_options,
    cmd_games_check,
    cmd_games_list,
    cmd_record,
    cmd_render,
)
from twolip.cli.learning import add_learning_options, cmd_learn, cmd_run
from twolip.cli.lists import add_ids_option, add_list_option
from twolip.cli.sweeps import (
    add_sweep_options,
    cmd_ablate,
    cmd_curves,
    cmd_records_import,
    cmd_transfer,
    generated_count,
    max_rounds,
)
from twolip.cli.tools import (
    cmd_evaluate,
    cmd_features_check,
    cmd_features_export,
    cmd_generate,
    cmd_report,
    cmd_show,
    cmd_unit,
)
from twolip.errors import TwolipError
from twolip.progress import NORMAL, QUIET, VERBOSE, configure_logging
from twolip.splits import GENERATED_SEED

MAX_GENERATED = BOUNDS["generated"].high
"""The most generated held-out instances a command (and a sweep unit) may ask for."""
MAX_HORIZON = BOUNDS["horizon"].high
"""The longest episode a command (and a sweep unit) may roll out."""


class _ImportGames(argparse.Action):
    """Imports the module as soon as the option is read, so that the command's task names,
    read after it, know the games it registers."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        import importlib

        name = str(values)
        path = Path(name)
        if path.suffix == ".py":
            if not path.is_file():
                parser.error(f"--games: no file {name}")
            folder = str(path.resolve().parent)
            if folder not in sys.path:
                sys.path.insert(0, folder)  # forked sweep workers import it by name too
            name = path.stem
        try:
            importlib.import_module(name)
        except ImportError as exc:
            parser.error(
                f"--games: cannot import {name!r} ({exc}); give a module on the Python path "
                "(PYTHONPATH) or the path of a .py file"
            )
        except Exception as exc:  # the module's own code failed: say so, not "a twolip bug"
            if os.environ.get("TWOLIP_DEBUG"):
                raise
            parser.error(f"--games: importing {name!r} failed: {type(exc).__name__}: {exc}")
        imported = getattr(namespace, self.dest, None) or []
        setattr(namespace, self.dest, [*imported, name])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twolip", description="Few-shot imitation by programmatic feature induction (TwoLIP)."
    )
    parser.add_argument("--version", action="version", version=f"twolip {__version__}")
    parser.add_argument(
        "--games",
        action=_ImportGames,
        metavar="MODULE",
        help="import MODULE (a module name, or a .py file) before the command, for the games "
        "it registers with twolip.games.register; repeatable; give it before the command",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("learn", help="learn a policy from expert demonstrations")
    p.add_argument("task", type=task, help="the task (any registered game; any case)")
    add_learning_options(p)
    p.add_argument(
        "--out",
        type=out_path,
        help="where to write the model (JSON; default runs/<task>-policy.json)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_learn)

    p = sub.add_parser("run", help="the main job: learn, evaluate, print the rule, write a report")
    p.add_argument(
        "task", nargs="?", type=task, default="StopTheFall", help="the task (default StopTheFall)"
    )
    add_learning_options(p)
    p.add_argument(
        "--generated",
        type=generated_count,
        default=100,
        help="generated held-out instances (0-100000)",
    )
    p.add_argument(
        "--gen-seed", type=gen_seed, default=GENERATED_SEED, help="seed of the generated instances"
    )
    p.add_argument(
        "--scale",
        type=scale,
        metavar="LO,HI",
        help="the generated held-out instances: " + SCALE_HELP + " (default: the generator's "
        "own sizes)",
    )
    p.add_argument("--out", type=out_path, help="output folder (default runs/<task>-<time>)")
    p.add_argument(
        "--force", action="store_true", help="overwrite the model and report a run left in --out"
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("curves", help="success vs demonstrations for several methods (Figure 3)")
    add_sweep_options(p)
    add_list_option(
        p,
        "--methods",
        default=["guided", "dsl", "lpp", "fcn"],
        metavar="METHOD",
        help="methods, comma- or space-separated (dsl:N and lpp:N set the program "
        "budget; lpp is the original LPP code's choices on the oracle DSL)",
    )
    p.set_defaults(func=cmd_curves)

    p = sub.add_parser("ablate", help="MAP vs mixture (Figure 4b) and repair rounds (Figure A.3)")
    add_sweep_options(p, demos=(1, 2, 3, 5, 10), llm=False)
    p.add_argument(
        "--repair-task",
        type=task,
        default="ReachForTheStar",
        help="the task whose repair-round budgets are swept",
    )
    p.add_argument(
        "--max-rounds",
        type=max_rounds,
        default=8,
        help="sweep repair-round budgets 0..R on --repair-task (R at most 100)",
    )
    p.set_defaults(func=cmd_ablate)

    p = sub.add_parser(
        "transfer", help="reuse a ReachForTheStar library on ReachTheCorner (Fig. 4a)"
    )
    add_sweep_options(p, demos=None, tasks=False, llm=False)
    p.add_argument(
        "--num-demos",
        type=argparse_type("num_demos"),
        default=10,
        help="demonstrations of ReachTheCorner",
    )
    p.set_defaults(func=cmd_transfer)

    p = sub.add_parser("unit", help="run one sweep unit given as JSON (for other executors)")
    p.add_argument("unit")
    p.set_defaults(func=cmd_unit)

    p = sub.add_parser("records", help="results folder tools")
    rsub = p.add_subparsers(dest="records_command", required=True)
    r = rsub.add_parser(
        "import", help="load records printed by `twolip unit` elsewhere into a results folder"
    )
    r.add_argument("files", type=Path, nargs="+", help="files of records, one a line (- = stdin)")
    r.add_argument("--out", type=out_path, required=True, help="results folder (results.sqlite)")
    r.set_defaults(func=cmd_records_import)

    p = sub.add_parser("evaluate", help="roll a learned policy out on instances")
    p.add_argument("model", type=Path)
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--split",
        choices=["test", "train"],
        default="test",
        help="canonical instances: test (10-19) or train (0-9)",
    )
    where.add_argument("--instances", type=Path, help="an instance file (JSON)")
    where.add_argument(
        "--generated",
        type=argparse_type("instances"),
        help=f"N freshly generated instances (at most {MAX_GENERATED})",
    )
    p.add_argument(
        "--gen-seed",
        type=gen_seed,
        default=GENERATED_SEED,
        help=f"seed of the generated instances (default {GENERATED_SEED}, as in run)",
    )
    p.add_argument("--scale", type=scale, metavar="LO,HI", help=SCALE_HELP + "; with --generated")
    p.add_argument(
        "--horizon",
        type=argparse_type("horizon"),
        help=f"steps per episode (default: the game's horizon, 200 for the built-in games; at "
        f"most {MAX_HORIZON})",
    )
    p.add_argument("--map", action="store_true", help="act by the MAP particle alone")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("generate", help="write fresh instances the expert solves to a file")
    p.add_argument("task", type=task)
    p.add_argument(
        "n",
        type=argparse_type("instances"),
        help=f"how many instances (at most {MAX_GENERATED})",
    )
    p.add_argument("--seed", type=seed, default=GENERATED_SEED, help="generator seed")
    p.add_argument("--scale", type=scale, metavar="LO,HI", help=SCALE_HELP)
    p.add_argument("-o", "--out", type=out_path, required=True, help="instance file (JSON)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("report", help="evaluate a saved model and write its HTML report")
    p.add_argument("model", type=Path)
    p.add_argument("--out", type=out_path, help="the report (default MODEL-report.html beside it)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.add_argument(
        "--generated",
        type=generated_count,
        default=100,
        help="generated held-out instances (0-100000; default 100, as in run)",
    )
    p.add_argument(
        "--gen-seed", type=gen_seed, default=GENERATED_SEED, help="seed of the generated instances"
    )
    p.add_argument("--scale", type=scale, metavar="LO,HI", help=SCALE_HELP + "; with --generated")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("games", help="the registered games: list them, check one")
    gsub = p.add_subparsers(dest="games_command", required=True)
    g = gsub.add_parser("list", help="every task, its gymnasium id and where it comes from")
    g.set_defaults(func=cmd_games_list)
    g = gsub.add_parser("check", help="run the game contract's checks on a task")
    g.add_argument("task", type=task)
    g.add_argument(
        "--generated",
        type=argparse_type("instances"),
        default=20,
        help="generated instances to play",
    )
    g.add_argument("--seed", type=seed, default=0, help="seed of the generated instances")
    g.set_defaults(func=cmd_games_check)

    p = sub.add_parser("render", help="draw an instance (.png) or the expert playing it (.gif)")
    p.add_argument("task", type=task)
    add_start_options(p)
    p.add_argument("-o", "--out", type=out_path, required=True, help="a .png or .gif file")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser(
        "record", help="play an episode from typed clicks into an episode file (--demos-file)"
    )
    p.add_argument("task", type=task)
    add_start_options(p)
    how = p.add_mutually_exclusive_group()
    how.add_argument(
        "--clicks", metavar="CLICKS", help="the clicks, e.g. '5,11 5,11' (default: type them)"
    )
    how.add_argument("--expert", action="store_true", help="let the expert play the episode")
    p.add_argument("-o", "--out", type=out_path, required=True, help="the episode file (JSON)")
    p.add_argument("--append", action="store_true", help="add the episode to an existing file")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("show", help="print a learned policy: the MAP rule, particles, features")
    p.add_argument("model", type=Path)
    p.add_argument(
        "--top", type=argparse_type("top"), default=5, help="particles to show (default 5)"
    )
    p.add_argument(
        "--all",
        action="store_true",
        help="also list every feature of the library, every refusal and the run's statistics",
    )
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("features", help="feature library tools")
    fsub = p.add_subparsers(dest="features_command", required=True)
    c = fsub.add_parser("check", help="filter a library on demonstrations and report collisions")
    c.add_argument("file", type=Path)
    c.add_argument("--task", required=True, type=task, help="the task the library is for")
    add_ids_option(
        c, "--demos", default=[0, 1, 2], help="demonstrated training instances, e.g. 0,1,2 or 0 1 2"
    )
    c.add_argument("--workers", type=workers, default=2, help="sandbox worker processes (1-64)")
    c.set_defaults(func=cmd_features_check)
    e = fsub.add_parser("export", help="write a learned policy's feature library to a file")
    e.add_argument("model", type=Path)
    e.add_argument("-o", "--out", type=out_path, required=True, help="the library file (JSON)")
    e.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    e.set_defaults(func=cmd_features_export)
    for command in leaf_parsers(parser):
        add_verbosity_options(command)
    for each in parsers_under(parser):
        each.formatter_class = DefaultsHelpFormatter
    return parser


def parsers_under(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parser and every (sub)command parser under it, once each, parents first (each
    one's ``prog`` is its command line, e.g. ``twolip features export``)."""
    found = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                found += parsers_under(child)
    return found


def leaf_parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """Every (sub)command parser that runs something: those with no subcommands."""
    return [
        p
        for p in parsers_under(parser)
        if not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)
    ]


def run() -> None:
    """The ``twolip`` command: :func:`main`, then the exit handlers and flushed output, and an
    exit without the interpreter's own teardown when no other thread is left. A learning
    process holds millions of small objects (program pools, enumerated grammars) whose freeing
    one by one adds about 0.3 s to every call and saves nothing."""
    code = main()
    if threading.active_count() > 1:  # someone else's thread: let the interpreter join it
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed, or a pipe the reader left
            code = code or 1
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. A :class:`~twolip.errors.TwolipError` (bad input, a bad file, an
    unreachable LLM) is one line and exit 2, as are argument errors (argparse); anything else is
    a bug: one line naming a log file that holds the traceback, exit 1, or the traceback itself
    with ``TWOLIP_DEBUG=1``. Names, sources and messages from untrusted features reach the
    terminal escaped."""
    with safe_io.terminal_safe_output():
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except BrokenPipeError:  # --help into a closed pipe
        return _stdout_closed()
    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    configure_logging(QUIET if quiet else VERBOSE if verbose else NORMAL)
    try:
        code: int = args.func(args)
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        return _stdout_closed()
    except TwolipError as exc:
        print(f"twolip: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("twolip: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get("TWOLIP_DEBUG"):
            raise
        log = _crash_log()
        print(
            f"twolip: internal error ({type(exc).__name__}: {exc}); this is a bug, the "
            f"traceback is in {log} (rerun with TWOLIP_DEBUG=1 to see it here)",
            file=sys.stderr,
        )
        return 1


def _crash_log() -> str:
    """Write the current exception's traceback to a fresh file; its path."""
    import tempfile
    import traceback

    fd, path = tempfile.mkstemp(prefix="twolip-crash-", suffix=".log")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(traceback.format_exc())
    return path


def _stdout_closed() -> int:
    """``twolip ... | head``: the reader left; stop quietly (no traceback at exit either)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 141  # 128 + SIGPIPE, what a shell reports for a process killed by the signal


if __name__ == "__main__":
    sys.exit(main())
