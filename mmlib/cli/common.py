"""What every ``mmlib`` command shares: the one-line error, output checks, progress on a
terminal, and the execution flags of the analyses that run many tasks."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mmlib.control import Progress
from mmlib.design import Design
from mmlib.errors import UserInputError
from mmlib.io import design_file
from mmlib.io.atomic import write_text_atomic
from mmlib.model.params import RobotParams
from mmlib.stages.layers import process_speed_level


class UsageError(UserInputError):
    """Bad input from the user; the message is printed as one line."""


# a word that starts like a negative number ("-5,3", "-1e-3"): a value, never one of our options
_NEGATIVE = re.compile(r"-\.?\d")


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]  # one line, not the usage block
        raise UsageError(message)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: Any = None
    ) -> tuple[Any, list[str]]:
        words = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(self._values_joined(words), namespace)

    def _values_joined(self, words: list[str]) -> list[str]:
        """``--offset-mm -5,3`` as ``--offset-mm=-5,3``: argparse reads a word that starts with
        a minus as an option unless it is a plain negative number, so a negative pair (or
        ``-1e-3``) after a flag that takes a value would be refused as a missing value."""
        out: list[str] = []
        i = 0
        while i < len(words):
            word, value = words[i], words[i + 1] if i + 1 < len(words) else ""
            if word == "--":
                return out + words[i:]
            action = self._option_string_actions.get(word)
            if action is not None and action.nargs is None and _NEGATIVE.match(value):
                out.append(f"{word}={value}")
                i += 2
            else:
                out.append(word)
                i += 1
        return out


def capped_note(asked_m_s: float | None, summary: dict) -> str | None:
    """A note when the process speed asked for is over what the torques allow (eq 17): the
    contour is marked at the lower level, and a person who typed --speed 5 should know. A
    job's contours on a layer with its own speed do not count: that speed is no cap of eq 17's."""
    v = process_speed_level(summary)
    if asked_m_s is None or v is None or v >= asked_m_s * (1 - 1e-3):
        return None
    return (
        f"the process speed {asked_m_s:g} m/s is over what the torque limits allow (eq 17): "
        f"marked at {v:.3f} m/s at most"
    )


def plural(n: int, word: str) -> str:
    """'1 contour', '3 contours'."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def check_outputs(*paths: str | Path | None) -> None:
    """Refuse, before any work, output paths that cannot be written: a folder or a missing folder."""
    for p in paths:
        if not p:
            continue
        p = Path(p)
        if p.is_dir():
            raise UsageError(f"output {p} is a folder: give a file name")
        if not p.parent.is_dir():
            raise UsageError(f"the folder of output {p} does not exist: create it first")


def check_out_folder(out: str | Path) -> None:
    """An output folder (created if missing) must not be a file."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise UsageError(f"--out {p} is a file, not a folder: give a folder for the results")


def read_design(path: str | Path, robot: RobotParams) -> Design:
    """A design file given as ``--design`` (of one contour or a job's); a bad one is a
    UsageError that starts with the file's name."""
    try:
        return design_file.from_json(Path(path).read_bytes(), robot)
    except design_file.DesignFileError as e:
        raise UsageError(f"{Path(path).name}: {e}") from None


def write(path: str | Path | None, text: str) -> None:
    """The file whole or not at all (a temporary file renamed)."""
    if path:
        write_text_atomic(path, text)


def progress_printer(enabled: bool) -> Progress | None:
    """A progress line rewritten in place on stderr (only on a terminal)."""
    if not enabled:
        return None

    def show(frac: float) -> None:
        sys.stderr.write(f"\r[mmlib] {frac * 100:5.1f} %")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def add_execution_arguments(p: argparse.ArgumentParser) -> None:
    """``--serial``, ``--scheduler``, ``--workers``, ``--task-seconds``, ``--quiet``: how the
    analyses that run many tasks use :func:`mmlib.analysis.parallel.map_tasks`."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="address of an existing Dask scheduler (default: a local cluster of processes)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="local cluster size (default: the CPU count)"
    )
    p.add_argument(
        "--task-seconds",
        type=positive,
        default=1.0,
        metavar="S",
        help="estimated work per task (default 1 s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines and no summary")


def check_workers(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be at least 1")
