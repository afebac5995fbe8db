"""The ``kfjax`` command line.

Each sub-command lives in its own module under :mod:`kfjax._commands`; a module there defines
``register(subparsers)`` which adds its parser and sets ``func`` (called with the parsed args; it
returns an exit status or None).  Modules are discovered automatically and listed alphabetically.

Errors from the :class:`kfjax.KfjaxError` family print one line ``kfjax: <message>`` on stderr and
exit with status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pkgutil
import re
import sys


def _enable_x64() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)


# sub-commands that read no IMU log file (no --recover option)
_NO_INPUT_FILE = {"demo", "simulate"}


@contextlib.contextmanager
def _kfjax_warnings_as_lines():
    """Print each :class:`kfjax.KfjaxWarning` as one line ``kfjax: warning: <message>`` on
    stderr (always, whatever the warning filters say); other warnings are shown as usual."""
    import warnings

    from kfjax.core.errors import KfjaxWarning

    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, KfjaxWarning):
            print(f"kfjax: warning: {' '.join(str(message).split())}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.simplefilter("always", KfjaxWarning)
        warnings.showwarning = show
        yield


def build_parser() -> argparse.ArgumentParser:
    from kfjax import __version__, _commands

    parser = argparse.ArgumentParser(
        prog="kfjax",
        description="Differentiable inertial-navigation calibration (strapdown, two-position KF, "
        "the KF-based loss F) in JAX.",
    )
    parser.add_argument("--version", action="version", version=f"kfjax {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{_commands.__name__}.{info.name}")
        module.register(sub)
    for name, cmd in sub.choices.items():
        if name not in _NO_INPUT_FILE:
            for leaf in _leaf_parsers(cmd):  # `import mcap X --recover`, not `import --recover`
                leaf.add_argument("--recover", action="store_true",
                                  help="read a truncated or corrupted MCAP input anyway, keeping "
                                       "its whole chunks before the damage (the loss is "
                                       "reported)")
    for cmd in dict.fromkeys(sub.choices.values()):
        for leaf in _leaf_parsers(cmd):
            # a value that starts with a minus sign and holds a list of numbers (--x -0.0063,0.01,
            # ..., --span -0.02,0.02) or a signed axis (--rotation -y,180) is a value, not an
            # option (argparse itself knows single numbers only)
            leaf._negative_number_matcher = NUMBER_LIST
    return parser


_NUMBER = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
#: A value that starts with a minus sign but is not an option: a number or a comma-separated
#: list of numbers, negative first (``-5``, ``-0.02,0.02``, ``-1e-3,2e-3``), or a signed axis
#: followed by numbers (``--rotation -y,180``).  No kfjax option is spelled like these.
NUMBER_LIST = re.compile(rf"^-({_NUMBER}|[xyzXYZ](?=,))(,[-+]?{_NUMBER})*$")


def _leaf_parsers(parser: argparse.ArgumentParser):
    """``parser`` itself, or the innermost parsers of its sub-commands (``import mcap``)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield parser
        return
    for action in subs:
        for child in dict.fromkeys(action.choices.values()):  # aliases once
            yield from _leaf_parsers(child)


def main(argv: list[str] | None = None) -> int:
    from kfjax.core.errors import KfjaxError

    parser = build_parser()
    args = parser.parse_args(argv)
    _enable_x64()
    from kfjax.core.compile_cache import enable_compile_cache

    enable_compile_cache()  # reruns load F and its gradient instead of compiling them again
    try:
        with _kfjax_warnings_as_lines():
            status = args.func(args)
    except KfjaxError as exc:
        if args.debug:
            raise
        msg = " ".join(str(exc).split())
        print(f"kfjax: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("kfjax: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
