"""Pieces shared by the command modules (no heavy imports here: the CLI must start fast)."""

from __future__ import annotations

import importlib

import typer
from typer.core import TyperGroup

__all__ = ["default_group", "block_subcommands", "optional_module"]


def optional_module(modname: str):
    """Import ``modname``, or None when that module itself is missing from this install.

    An import error from inside the module (a broken dependency) is raised, not hidden.
    """
    try:
        return importlib.import_module(modname)
    except ModuleNotFoundError as exc:
        if exc.name == modname:
            return None
        raise


def default_group(default: str) -> type[TyperGroup]:
    """A typer group class whose first argument, when not a command name, goes to ``default``.

    ``reclaim gaps CLOUD`` then means ``reclaim gaps detect CLOUD`` while ``reclaim gaps evaluate``
    still reaches its own command.
    """

    class _DefaultGroup(TyperGroup):
        def parse_args(self, ctx, args):  # noqa: D102
            if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
                args = [default, *args]
            return super().parse_args(ctx, args)

    _DefaultGroup.__name__ = f"DefaultTo{default.title()}"
    return _DefaultGroup


def block_subcommands(app: typer.Typer, verb: str, attr: str, blocks: tuple[str, ...], help_text: str) -> None:
    """Register ``reclaim VERB BLOCK``: one subcommand per block whose command module has ``attr``.

    ``reclaim train screws ...`` runs :func:`reclaim.commands.screws.train`, and so on; a block
    whose module is missing in this install is left out.
    """
    sub = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help=help_text)
    for block in blocks:
        mod = optional_module(f"reclaim.commands.{block}")
        fn = getattr(mod, attr, None) if mod is not None else None
        if fn is not None:
            sub.command(block, help=(fn.__doc__ or "").strip().split("\n")[0] or None)(fn)
    app.add_typer(sub, name=verb)
