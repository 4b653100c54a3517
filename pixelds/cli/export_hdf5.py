"""Export a pixelds dataset to one HDF5 file in the robomimic layout (data/demo_<i>/obs, next_obs,
actions, rewards, dones; num_samples, total and env_args attributes; mask/train and mask/valid).
The file appears only when complete; an existing file is kept unless --force."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``pixelds export-hdf5``."""
    p.add_argument("root", metavar="DIR", help="dataset folder (the one holding meta/ and data/)")
    p.add_argument("out", metavar="OUT.hdf5", help="HDF5 file to write")
    p.add_argument("--force", action="store_true", help="replace OUT.hdf5 if it exists")


def run(args: argparse.Namespace) -> int:
    """Export; bad input raises PixeldsError, which ``pixelds.cli.main`` prints as one line."""
    from pixelds.data.hdf5_export import export_hdf5

    res = export_hdf5(args.root, args.out, force=args.force)
    print(
        f"{res.out}: {res.demos} demos, {res.total} transitions, "
        f"{res.bytes / 1e6:.1f} MB in {res.wall_s:.1f} s"
    )
    return 0
