"""CLI commands, one module per task; each has ``register(app: typer.Typer) -> None``.

Modules here import only typer and pathlib at the top; the library is imported inside the
command functions so that ``reclaim --help`` starts fast.
"""
