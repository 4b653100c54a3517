"""The ``pixelds`` command: one sub-command per module in this package."""

from __future__ import annotations

import argparse
import importlib
import sys

from pixelds.errors import PixeldsError

# name -> module under pixelds.cli providing ``add_arguments(parser)`` and ``run(args) -> int``
COMMANDS = {
    "render": "Roll out the expert on one seed and save a picture of every step.",
    "generate": "Write expert rollouts as a LeRobot dataset (resumable, sharded, Ray-capable).",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pixelds",
        description="Pixel-wise pick/place learning from demonstrations: tasks, expert, datasets, training.",
    )
    parser.add_argument("--version", action="version", version=f"pixelds {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_text in COMMANDS.items():
        module = importlib.import_module(f"pixelds.cli.{name.replace('-', '_')}")
        p = sub.add_parser(name, help=help_text, description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def _version() -> str:
    from pixelds import __version__

    return __version__


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._module.run(args) or 0)
    except (PixeldsError, ValueError, OSError) as exc:
        # Bad input and I/O problems get one clear line, not a traceback.
        print(f"pixelds {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"pixelds {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
