"""``reclaim evaluate BLOCK ...``: evaluate a block against ground truth.

Blocks: screws, components, wires, gaps, predicates, bookkeeping.

Each block's command module provides its ``evaluate`` function; this module only gathers them.
"""

from __future__ import annotations

import typer

from ._common import block_subcommands

BLOCKS = ("screws", "components", "wires", "gaps", "predicates", "bookkeeping")


def register(app: typer.Typer) -> None:
    block_subcommands(app, "evaluate", "evaluate", BLOCKS,
                      "Evaluate a block against ground truth (figures and pictures).")
