"""What every ``tipover`` sub-command shares: argument types, suffix checks, exit codes."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_INPUT = 2
"""Exit code for bad input (a file, an option): one line on stderr, never a traceback."""


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def check_suffix(path: str | None, option: str, accepted: Sequence[str]) -> None:
    """Refuse a file given to ``option`` (``--out``, ``TRAJECTORY``) whose name does not end in
    one of ``accepted`` (any case), with an :class:`~core.errors.InputError` naming the option
    and the suffixes it accepts.  Commands call it before any work, so a mistyped output name
    costs nothing and never silently gets another format."""
    from tipover.core.errors import InputError

    if path is None:
        return
    suffix = Path(path).suffix
    if suffix.lower() not in accepted:
        what = f"unknown file name suffix {suffix!r}" if suffix else "no file name suffix"
        raise InputError(f"{what} for {option}", source=path, hint=f"{option} accepts {', '.join(accepted)}")


def nominal_arg(text: str) -> str | float:
    """argparse type of ``--nominal``: ``first``, ``max`` or a positive alpha_nom."""
    if text in ("first", "max"):
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected first, max or a positive number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"a nominal value must be positive, got {text}")
    return value


def run_guarded(args: argparse.Namespace) -> int:
    """Run ``args.run(args)``; input errors become one line on stderr and exit code 2."""
    from tipover.core.errors import InputError

    try:
        return int(args.run(args))
    except InputError as e:
        print(f"tipover: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as e:
        print(f"tipover: error: {e.filename or ''}: {e.strerror}", file=sys.stderr)
        return EXIT_INPUT
