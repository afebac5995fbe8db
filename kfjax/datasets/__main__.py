"""``python -m kfjax.datasets``: list the shipped data sets, or ``--regenerate`` the MCAP copies
of the imucal sessions from their CSV files."""

from __future__ import annotations

import sys

from kfjax.datasets import list_datasets, regenerate


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--regenerate"]:
        import jax

        jax.config.update("jax_enable_x64", True)
        for p in regenerate():
            print(f"wrote {p}")
        return 0
    if argv:
        print("usage: python -m kfjax.datasets [--regenerate]", file=sys.stderr)
        return 2
    for d in list_datasets():
        print(f"{d['name']:28s} {d['licence']:42s} {d['description']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
