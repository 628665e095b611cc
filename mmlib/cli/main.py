"""The ``mmlib`` command: the macro-micro pipeline, jobs, analyses and the dual-arm simulation,
headless (the interfaces are in ``docs/interfaces.md``).

Bad input (a :class:`mmlib.errors.UserInputError`, a file that cannot be read) ends with exit
status 2 and one line on stderr that names the problem, no traceback. Anything else is a bug, not
the user's input: exit status 1, one line saying so and where its traceback was written (``--debug``
or ``MMLIB_DEBUG=1`` prints it instead).
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
import traceback
from collections.abc import Sequence

from mmlib import __version__
from mmlib.cli.common import Parser
from mmlib.errors import UserInputError
from mmlib.extras import missing_extra

EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
MAX_MESSAGE = 360  # characters of the error line
# (command, its module, help): a command's module is imported only when it runs (``mmlib run``
# need not load the dual-arm model, the calibration or Dask)
COMMANDS = (
    ("run", "mmlib.cli.run", "split, plan, simulate and export a contour or a saved design"),
    ("job", "mmlib.cli.job", "every contour of a drawing in one continuous, simulated motion"),
    ("montecarlo", "mmlib.cli.montecarlo", "error percentiles under model mismatch"),
    ("dualarm", "mmlib.cli.dualarm", "dual-arm coordinated carrying ([P2])"),
    ("batch", "mmlib.cli.batch", "plan every contour of a drawing (or every file of a folder)"),
    ("sweep", "mmlib.cli.sweep", "a grid or Monte Carlo study over the design's parameters"),
    ("calibrate", "mmlib.cli.calibrate", "a scanner field correction from measured points"),
    ("examples", "mmlib.cli.examples", "the example contours, studies and robot files"),
)


def _first_paragraph(doc: str) -> str:
    """A docstring's first paragraph as ``--help`` prints it: one line, no reST markup."""
    return " ".join(doc.split("\n\n")[0].split()).replace("``", "")


def _path(name: object) -> str:
    """A file name for the error line: a very long one keeps its start and its end."""
    text = str(name)
    return text if len(text) <= 120 else f"{text[:40]}…{text[-60:]}"


def build_parser(argv: Sequence[str] | None = None) -> Parser:
    """The parser; only the command named in ``argv`` (default: ``sys.argv``) gets its options,
    so only its module is imported (the others are listed by name and help)."""
    words = list(sys.argv[1:] if argv is None else argv)
    chosen = next((w for w in words if not w.startswith("-")), None)
    parser = Parser(prog="mmlib", description=_first_paragraph(__doc__ or ""))
    parser.add_argument("--version", action="version", version=f"mmlib {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name, module, text in COMMANDS:
        p = sub.add_parser(name, help=text, description=text)
        if chosen == name:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            p.set_defaults(func=getattr(mod, "run_command", None) or mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in words or bool(os.environ.get("MMLIB_DEBUG"))
    words = [w for w in words if w != "--debug"]
    try:
        args = build_parser(words).parse_args(words)
        return int(args.func(args) or 0)
    except UserInputError as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
    except ImportError as e:  # an optional library this command needs (mmlib.extras)
        missing = missing_extra(e)
        if missing is None:
            return internal_error(e, debug)
        msg = missing
    except FileNotFoundError as e:
        msg = f"no such file or folder: {_path(e.filename)}"
    except (IsADirectoryError, NotADirectoryError, PermissionError) as e:
        msg = f"cannot read or write {_path(e.filename)}: {e.strerror}"
    except OSError as e:
        what = f" {_path(e.filename)}" if getattr(e, "filename", None) else ""
        msg = f"cannot read or write{what}: {e.strerror or e}"
    except MemoryError:
        msg = "out of memory: the input is too large; simplify or split it"
    except KeyboardInterrupt:
        sys.stderr.write("mmlib: interrupted\n")
        return 130
    except Exception as e:  # a bug, not the input: said so, with its traceback kept
        return internal_error(e, debug)
    if len(msg) > MAX_MESSAGE:  # a sentence, not a dump (a 5000-character path, say)
        msg = msg[: MAX_MESSAGE - 1] + "…"
    sys.stderr.write(f"mmlib: error: {msg}\n")
    return EXIT_BAD_INPUT


def internal_error(e: BaseException, debug: bool) -> int:
    """Report a bug: the traceback on stderr (``debug``) or in a file the one line names."""
    text = "".join(traceback.format_exception(e))
    if debug:
        sys.stderr.write(text)
        where = "above"
    else:
        with tempfile.NamedTemporaryFile(
            "w", prefix="mmlib-traceback-", suffix=".txt", delete=False
        ) as f:
            f.write(text)
        where = f"in {f.name}"
    sys.stderr.write(
        f"mmlib: internal error ({type(e).__name__}): a bug, not your input; please report it "
        f"with the input files (traceback {where}; --debug prints it)\n"
    )
    return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
