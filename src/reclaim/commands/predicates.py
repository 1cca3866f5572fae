"""``reclaim evaluate predicates``: precision and recall of the derived predicates on rendered drives.

    reclaim evaluate predicates --synthetic N [--seed S] [--stage ST] [--size WxH] [--json]

Each drive is rendered fresh (scene i from ``default_rng([seed, i])``), analysed with the shipped
models and its predicates compared with the truth's (see :mod:`reclaim.eval.predicates`): end to
end, and given detection (only the predicates whose entities were all detected).
"""

from __future__ import annotations

from typing import Annotated

import typer

__all__ = ["evaluate"]


def _f(v: float) -> str:
    return "-" if v != v else f"{v:.3f}"


def evaluate(
    synthetic: Annotated[int, typer.Option("--synthetic", help="render and analyse this many fresh drives")] = 0,
    seed: Annotated[int, typer.Option("--seed", help="base seed of the drives (scene i: [seed, i])")] = 900_000,
    stage: Annotated[str, typer.Option("--stage", help="disassembly stage, or 'any' (random per drive)")] = "lid_off",
    size: Annotated[str, typer.Option("--size", help="image size WIDTHxHEIGHT")] = "1382x986",
    threads: Annotated[int | None, typer.Option("--threads", help="torch CPU threads")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the evaluation as JSON")] = False,
) -> None:
    """Predicate precision and recall (screw_fastens, contains, next_to, gap_between) on rendered drives."""
    import json

    from .._codec import clean_json
    from ..errors import InputError
    from ..eval.predicates import evaluate_synthetic, tp_text
    from ..synth.render import STAGES

    if synthetic <= 0:
        raise InputError("reclaim evaluate predicates: expected --synthetic N (N > 0)")
    if stage != "any" and stage not in STAGES["hdd"]:
        raise InputError(f"--stage: expected one of {', '.join(STAGES['hdd'])} or 'any', found {stage!r}")
    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError as exc:
        raise InputError(f"--size: expected WIDTHxHEIGHT, found {size!r}") from exc
    if threads:
        import torch

        torch.set_num_threads(int(threads))
    ev = evaluate_synthetic(synthetic, seed, stage=None if stage == "any" else stage, size=(w, h),
                            progress=not as_json)
    if as_json:
        typer.echo(json.dumps(clean_json(ev.to_dict()), allow_nan=False))
        return
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"predicates on {ev.n_scenes} rendered drives (stage {stage}, seed {seed})",
              caption="e2e: end to end, every predicate (detection misses included); gd: given detection, "
                      "only predicates whose entities were all detected and matched; gap_between_rim: a named pair is "
                      "true when both parts border the found cavity, and a cavity is found when one true pair "
                      "names it (TP a/b: a true pairs, b cavities found; docs/relations.md)")
    t.add_column("predicate", no_wrap=True)
    for reading in ("e2e", "gd"):
        for col in ("P", "R", "TP", "FP", "FN"):
            t.add_column(f"{reading} {col}", justify="right", no_wrap=True)
    for r in ev.rows():
        t.add_row(r["predicate"], _f(r["e2e_precision"]), _f(r["e2e_recall"]), tp_text(r, "e2e"), str(r["e2e_fp"]),
                  str(r["e2e_fn"]), _f(r["gd_precision"]), _f(r["gd_recall"]), tp_text(r, "gd"), str(r["gd_fp"]),
                  str(r["gd_fn"]))
    con = Console()
    if con.width < 110:  # the table needs about 110 columns (pipes and narrow terminals report 80)
        con = Console(width=110)
    con.print(t)
    for kind, c in ev.entities.items():
        con.print(f"{kind}: {c['matched']} of {c['truth']} found, {c['predicted']} predicted")
