"""The ``stabkit`` command: argument parsing and error handling.

Every :class:`~stabkit.errors.StabkitError` becomes one line on stderr and exit
code 2; argparse's own usage errors are made one line too. As a last line of
defence, a RecursionError, MemoryError or OverflowError that escaped every
check is one line (asking for a bug report) and exit code 2, not a traceback.
"""
from __future__ import annotations

import argparse
import gc
import sys
from typing import Callable, Sequence

from ..errors import StabkitError
from .common import drop_notes, flush_notes
from . import bounds_cmd, report_cmd, simulate_cmd, sweep_cmd, validate_cmd

EXIT_OK = 0
EXIT_DISAGREE = 1
EXIT_USAGE = 2


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing a usage block and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{self.prog}: {message}")

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}{_hint(self, ns, extras)}")
        return ns


def _options(parser: argparse.ArgumentParser, ns: argparse.Namespace) -> list[str]:
    """The option strings of ``parser`` and of the sub-command ``ns`` chose."""
    out = []
    for action in parser._actions:
        out += [o for o in action.option_strings if o.startswith("--")]
        if isinstance(action, argparse._SubParsersAction):
            sub = action.choices.get(getattr(ns, "command", None) or "")
            if sub is not None:
                out += _options(sub, ns)
    return out


def _hint(parser: argparse.ArgumentParser, ns: argparse.Namespace, extras: list[str]) -> str:
    """``" (did you mean --K?)"`` for a mistyped option: same letters in another case first, then close matches.

    (argparse of Python 3.11 has no ``suggest_on_error``.)
    """
    import difflib

    options = _options(parser, ns)
    hints = []
    for word in extras:
        if not word.startswith("-") or word == "-":
            continue
        name = word.split("=", 1)[0]
        same = [o for o in options if o.lower() == name.lower() or o.lower() == "-" + name.lower()]
        match = same or difflib.get_close_matches(name, options, n=1, cutoff=0.6)
        if match:
            hints.append(f"{name} -> {match[0]}")
    if not hints:
        return ""
    if len(hints) == 1:
        return f" (did you mean {hints[0].split(' -> ')[1]}?)"
    return f" (did you mean: {', '.join(hints)}?)"


def build_parser() -> argparse.ArgumentParser:
    """The full command-line interface (one sub-command per job)."""
    parser = _Parser(prog="stabkit", description="Stability of sampled-data haptic interfaces with brakes and motors.")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"stabkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    bounds_cmd.add_parser(sub)
    simulate_cmd.add_parser(sub)
    validate_cmd.add_parser(sub)
    sweep_cmd.add_parser(sub)
    report_cmd.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    drop_notes()
    try:
        args = parser.parse_args(argv)
        handler: Callable[[argparse.Namespace], int] = args.handler
        code = handler(args)
        flush_notes()  # after the run: a refused input stays one line on stderr
        return code
    except _UsageError as exc:
        drop_notes()
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except StabkitError as exc:
        drop_notes()
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        drop_notes()
        print("error: interrupted", file=sys.stderr)
        return 130
    except (RecursionError, MemoryError, OverflowError) as exc:
        drop_notes()
        # A check is missing somewhere: still one line, and the exit code of bad input.
        what = ("input nested too deeply" if isinstance(exc, RecursionError)
                else "out of memory" if isinstance(exc, MemoryError) else "a number out of range")
        detail = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        print(f"error: internal: {what} ({detail}); no check caught it, please report this with the command line",
              file=sys.stderr)
        return EXIT_USAGE
    except _Terminated:
        drop_notes()
        print("error: terminated", file=sys.stderr)
        return 143


class _Terminated(Exception):
    """SIGTERM arrived: unwind like Ctrl-C (a sweep terminates its workers, partial files are removed)."""


def _on_sigterm(signum, frame) -> None:
    raise _Terminated()


def run() -> None:
    """Console-script wrapper: SIGTERM unwinds cleanly, exit with :func:`main`'s code."""
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)
    code = main()
    # The interpreter's teardown runs the cyclic collector over every object left (a report's figures and
    # analyses: about 0.7 s of CPU); frozen objects are skipped, and the memory goes back at exit anyway.
    gc.freeze()
    sys.exit(code)
