"""The ``pixelds`` command: one sub-command per module in this package."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from pixelds.errors import PixeldsError

# name -> one-line help. Each lives in pixelds/cli/<name with - as _>.py and provides
# ``add_arguments(parser)`` and ``run(args) -> int``; only the invoked one is imported.
COMMANDS = {
    "render": "Roll out the expert on one seed and save a picture of every step.",
    "generate": "Write expert rollouts as a LeRobot dataset (resumable, sharded, Ray-capable).",
    "validate": "Check a dataset: schema, counts, loadability, tau* consistency, digest.",
    "export-hdf5": "Export a dataset to HDF5 in the robomimic layout.",
    "card": "Render the dataset card (README.md + preview.png) into a dataset folder.",
    "view": "Write one dataset episode as an HTML page, with what a policy thinks of each state.",
    "push": "Publish a dataset, or a trained policy, with its card on the Hugging Face Hub.",
    "recipes": "List the recipes that ship with pixelds (pixelds train NAME runs one).",
    "train": "Train from a recipe: pre-fill, pretrain offline, fine-tune online, evaluate.",
    "eval": "Evaluate a trained network on held-out seeds (or offline against a dataset).",
    "sweep": "Run a recipe over seeds and variants, locally in parallel or on Ray.",
    "plot": "Learning curves over seeds and a table of final held-out success.",
}


def _module(name: str):
    return importlib.import_module(f"pixelds.cli.{name.replace('-', '_')}")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported and given its arguments."""
    parser = argparse.ArgumentParser(
        prog="pixelds",
        description="Pixel-wise pick/place learning from demonstrations: tasks, expert, datasets, training.",
    )
    parser.add_argument("--version", action="version", version=f"pixelds {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if command == name:
            module = _module(name)
            # The module's docstring, its reST literals (``x``) shown as plain text.
            p.description = (module.__doc__ or help_text).replace("``", "")
            p.formatter_class = argparse.RawDescriptionHelpFormatter
            module.add_arguments(p)
            p.set_defaults(_module=module)
    return parser


def _version() -> str:
    from pixelds import __version__

    return __version__


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args, extra = parser.parse_known_args(argv)
    # argparse takes KEY=VALUE overrides only before the first flag; accept them after flags too.
    if extra and hasattr(args, "overrides") and all("=" in a and not a.startswith("-") for a in extra):
        args.overrides = [*args.overrides, *extra]
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return int(args._module.run(args) or 0)
    except BrokenPipeError:
        # The reader stopped early (`| head`, `| grep -q`): what it wanted was printed, so not an error.
        # Point stdout at devnull so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (PixeldsError, ValueError, OSError) as exc:
        # Bad input and I/O problems get one clear line, not a traceback.
        print(f"pixelds {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"pixelds {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
