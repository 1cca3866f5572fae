"""``reclaim train BLOCK ...``: train a learned block (screws, components, wires).

Each block's command module provides its ``train`` function; this module only gathers them.
"""

from __future__ import annotations

import typer

from ._common import block_subcommands

BLOCKS = ("screws", "components", "wires")


def register(app: typer.Typer) -> None:
    block_subcommands(app, "train", "train", BLOCKS,
                      "Train a block's model on a data folder (progress bar, checkpoints, resume).")
