"""The ``jaxins`` command line.

Each sub-command lives in its own module of this package and provides
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``run(args) -> int``.  Bad input raises :class:`jaxins.RecordError` (or another
``ValueError``/``OSError`` with a one-sentence message); :func:`main` prints that sentence and
exits with status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from jaxins.record import LONG_AXES

__all__ = ["main", "parse_args"]

# module names under jaxins.cli, in the order shown by --help
COMMANDS = (
    "summary",
    "simulate",
    "allan",
    "bench",
    "reconstruct",
    "montecarlo",
    "tune",
    "report",
    "track",
)


def _enable_compilation_cache() -> None:
    """Persist compiled XLA programs between runs (JAX's persistent compilation cache).

    The cache lives in ``$JAXINS_CACHE_DIR`` or ``~/.cache/jaxins/jax``; set
    ``JAXINS_CACHE_DIR=off`` to disable it.
    """
    from jaxins._aot import use_persistent_cache

    where = os.environ.get("JAXINS_CACHE_DIR", os.path.expanduser("~/.cache/jaxins/jax"))
    if where.lower() == "off":
        return
    try:
        os.makedirs(where, exist_ok=True)
    except OSError:
        return
    use_persistent_cache(where)


class _HelpFormatter(argparse.HelpFormatter):
    """Shows each option's default where it has one (and the help does not say it already),
    and drops the docstrings' ````literal```` markers."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and default not in (None, False, [], argparse.SUPPRESS)
            and "default" not in text
        ):
            text += " (default: %(default)s)"
        return text

    def _format_text(self, text: str) -> str:
        return super()._format_text(text.replace("``", ""))


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jaxins",
        description="Reconstruct torpedo-pile launches from MEMS IMU records.",
    )
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"jaxins.cli.{name}")
        except ModuleNotFoundError as error:
            if error.name == f"jaxins.cli.{name}":  # that command is not written yet
                continue
            raise
        module.register(sub)
    return parser


def _one_sentence(error: BaseException) -> str:
    text = str(error).strip() or type(error).__name__
    if isinstance(error, OSError) and error.filename is not None:
        text = f"cannot read {error.filename}: {error.strerror or text}"
    return text if text.endswith((".", "?", "!")) else text + "."


#: options whose values may start with a dash: argparse takes ``--long-axis -x`` for an
#: option ``-x`` with no value, so such a pair is joined (``--long-axis=-x``) first; the
#: value is an axis, or a comma-separated list of them
_DASHED_VALUES = ("--long-axis", "--long-axes")


def _is_axis_list(value: str | None) -> bool:
    return value is not None and all(part in LONG_AXES for part in value.split(","))


def _join_dashed_values(argv: Sequence[str]) -> list[str]:
    out: list[str] = []
    for token in argv:
        if out and out[-1] in _DASHED_VALUES and token.startswith("-") and _is_axis_list(token):
            out[-1] += "=" + token
        else:
            out.append(token)
    return out


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line ``argv`` (default ``sys.argv[1:]``) parsed, a long axis written
    ``--long-axis -x`` included; a bad one exits 2 with argparse's one-line message."""
    argv = sys.argv[1:] if argv is None else argv
    return build_parser().parse_args(_join_dashed_values(argv))


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if os.environ.get("JAXINS_X64", "1") != "0":
        from jaxins.precision import enable_float64

        enable_float64()
    _enable_compilation_cache()
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as error:
        print(f"jaxins {args.command}: error: {_one_sentence(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("jaxins: interrupted.", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
