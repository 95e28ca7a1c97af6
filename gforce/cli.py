"""The ``gforce`` command: run, batch, validate and schema.

::

    gforce run FILE [--out DIR] [--set PATH=VALUE ...]
    gforce batch FILES|DIR ... [--workers N] [--scheduler ADDRESS] [--resume] [--out DIR]
    gforce validate FILE ...
    gforce schema [--out FILE]

Exit codes: 0 success, 1 a run failed (a job's analysis raised, or the batch was
interrupted), 2 invalid input -- a problem file (every issue printed, one a line,
as ``file:line:column: field.path: message``), an output directory that is not
writable, an unreachable scheduler, a bad option.  No Python traceback is ever
printed (set ``GFORCE_TRACEBACK=1`` to see one for an internal error).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
import warnings
from collections.abc import Sequence
from typing import Any, TextIO

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FAILED", "EXIT_INVALID"]

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # exit 2 with usage, never a traceback
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID, f"gforce: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``gforce`` command."""
    p = _Parser(prog="gforce", description="Problem files for dextrous hands: run, batch, "
                "validate, schema.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"gforce {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    sets = {"action": "append", "default": [], "metavar": "PATH=VALUE",
            "help": "set a field before validation (YAML value), e.g. "
                    "--set analyses[0].wrench.t_final=0.1"}

    r = sub.add_parser("run", help="run one problem file (all its jobs, in this process)")
    r.add_argument("file")
    r.add_argument("--out", default="results", help="output directory (default: results)")
    r.add_argument("--set", dest="sets", **sets)
    r.add_argument("--quiet", action="store_true", help="print only where the files are")

    b = sub.add_parser("batch", help="run problem files' jobs on a Dask cluster")
    b.add_argument("paths", nargs="+", metavar="FILES|DIR")
    b.add_argument("--workers", type=int, default=None,
                   help="local cluster size (default: one per core)")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    b.add_argument("--resume", action="store_true", help="skip jobs already finished in --out")
    b.add_argument("--out", default="results", help="output directory (default: results)")
    b.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--set", dest="sets", **sets)

    v = sub.add_parser("validate", help="check problem files; print every issue")
    v.add_argument("files", nargs="+")
    v.add_argument("--set", dest="sets", **sets)

    s = sub.add_parser("schema", help="print the problem-file JSON Schema")
    s.add_argument("--out", default=None, help="write it to this file instead")
    return p


def _problem_files(paths: Sequence[str]) -> list[str]:
    out: list[str] = []
    for p in paths:
        if os.path.isdir(p):
            found = sorted(f for f in os.listdir(p) if f.endswith((".yaml", ".yml")))
            out.extend(os.path.join(p, f) for f in found)
        else:
            out.append(p)
    return out


def _load_all(files: Sequence[str], sets: Sequence[str]) -> list[Any]:
    """Load every file; raise one :class:`SpecErrors` with all their issues."""
    import numpy as np

    from .spec import SpecErrors, load_problem, parse_overrides

    overrides = parse_overrides(list(sets))
    loaded, issues = [], []
    for f in files:
        # bad numbers (1e308 joint offsets, ...) are reported as issues, not as warnings
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                loaded.append(load_problem(f, overrides=overrides))
            except SpecErrors as exc:
                issues.extend(exc.issues)
    if issues:
        raise SpecErrors(issues)
    return loaded


def _cmd_validate(args: argparse.Namespace, out: TextIO) -> int:
    files = _problem_files(args.files)
    if not files:
        print("gforce: no problem files given", file=sys.stderr)
        return EXIT_INVALID
    for lp in _load_all(files, args.sets):
        print(f"{lp.source}: ok ({len(lp.jobs)} job{'s' if len(lp.jobs) != 1 else ''}, "
              f"analyses: {', '.join(a.type for a in lp.problem.analyses)})", file=out)
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace, out: TextIO) -> int:
    from .spec import json_schema

    text = json.dumps(json_schema(), indent=2) + "\n"
    if args.out:
        from .batch.outputs import write_atomic

        try:
            write_atomic(args.out, text.encode())
        except OSError as exc:
            print(f"gforce: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return EXIT_INVALID
        print(f"schema written to {args.out}", file=out)
    else:
        out.write(text)
    return EXIT_OK


def _short(v: Any, width: int = 40) -> str:
    text = str(v)
    return text if len(text) <= width else text[: width - 3] + "..."


def _print_job(result: dict[str, Any], folder: str, out: TextIO, quiet: bool) -> None:
    job = result["job"]
    point = ", ".join(f"{k} = {_short(v)}" for k, v in (job.get("overrides") or {}).items())
    if not quiet:
        print(f"{job['name']} [{job['id']}]{' ' + point if point else ''}: {result['status']}",
              file=out)
        for line in result.get("summary", []):
            print(f"  {line}", file=out)
        if result.get("error"):
            e = result["error"]
            where = f" in {e['analysis']}" if e.get("analysis") else ""
            print(f"  failed{where}: {e['type']}: {e['message']}", file=out)
    files = ", ".join(["result.json", *result.get("files", [])])
    print(f"  files: {folder}{os.sep} ({files})", file=out)


def _cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    from .batch import prepare_output_dir, run_batch

    (lp,) = _load_all([args.file], args.sets)
    prepare_output_dir(args.out)

    def show(o: Any, folder: str) -> None:
        _print_job(o.result, folder, out, args.quiet)

    report = run_batch(lp.jobs, args.out, serial=True, progress=False, on_output=show)
    if report.total > 1 and not args.quiet:
        print(f"{report.total} jobs, {report.failed} failed; summary: "
              f"{os.path.join(args.out, 'summary.csv')}", file=out)
    return EXIT_OK if report.ok else EXIT_FAILED


def _cmd_batch(args: argparse.Namespace, out: TextIO) -> int:
    from .batch import format_table, prepare_output_dir, run_batch

    if args.workers is not None and args.workers < 1:
        print("gforce: error: --workers must be >= 1", file=sys.stderr)
        return EXIT_INVALID
    files = _problem_files(args.paths)
    if not files:
        print(f"gforce: no problem files (*.yaml) in {' '.join(args.paths)}", file=sys.stderr)
        return EXIT_INVALID
    loaded = _load_all(files, args.sets)
    prepare_output_dir(args.out)
    jobs = [j for lp in loaded for j in lp.jobs]
    report = run_batch(jobs, args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, serial=args.serial,
                       progress=not args.no_progress)
    print(format_table(report.rows, max_rows=40), file=out)
    print(f"{report.total} jobs: {report.ran} run, {report.skipped} already finished, "
          f"{report.failed} failed ({report.engine}, {report.wall_s:.1f} s); summary: "
          f"{os.path.join(args.out, 'summary.csv')}", file=out)
    return EXIT_OK if report.ok else EXIT_FAILED


def main(argv: Sequence[str] | None = None, *, out: TextIO | None = None) -> int:
    """Run the ``gforce`` command with ``argv`` (default ``sys.argv[1:]``); returns the
    exit code."""
    from .batch import OutputDirError, SchedulerUnreachable
    from .errors import GforceError
    from .spec import SpecErrors

    stream = sys.stdout if out is None else out
    parser = build_parser()
    args = parser.parse_args(None if argv is None else list(argv))
    commands = {"run": _cmd_run, "batch": _cmd_batch, "validate": _cmd_validate,
                "schema": _cmd_schema}
    try:
        return commands[args.command](args, stream)
    except SpecErrors as exc:
        print(str(exc), file=sys.stderr)
        n = len(exc.issues)
        print(f"gforce: {n} problem{'s' if n != 1 else ''} found; nothing was run",
              file=sys.stderr)
        return EXIT_INVALID
    except (OutputDirError, SchedulerUnreachable) as exc:
        print(f"gforce: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print("gforce: interrupted; every finished job's folder is complete, and "
              "`gforce batch ... --resume` goes on from there", file=sys.stderr)
        return EXIT_FAILED
    except GforceError as exc:
        print(f"gforce: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - no traceback reaches the user
        if os.environ.get("GFORCE_TRACEBACK"):
            traceback.print_exc()
        print(f"gforce: internal error: {type(exc).__name__}: {exc} (set GFORCE_TRACEBACK=1 "
              "to see where)", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
