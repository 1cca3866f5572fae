"""``reclaim evaluate bookkeeping``: the bookkeeping against rendered disassembly sequences."""

from __future__ import annotations

from typing import Annotated

import typer

__all__ = ["evaluate"]


def evaluate(
    sequences: Annotated[int, typer.Option("--sequences", min=1, help="number of fresh rendered sequences")] = 3,
    seed: Annotated[int, typer.Option("--seed", help="seed of the first sequence (the others follow)")] = 7000,
    size: Annotated[str, typer.Option("--size", help="image WIDTHxHEIGHT")] = "1382x986",
    truth: Annotated[bool, typer.Option("--truth", help="feed each look's exact truth instead of the models "
                                                        "(the bookkeeping alone)")] = False,
    threads: Annotated[int | None, typer.Option("--threads", help="torch CPU threads")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON (with every step)")] = False,
) -> None:
    """Score the bookkeeping on rendered disassembly sequences (removals, moves, unchanged scenes, failed actions).

    Prints, per event kind, how many truth events the bookkeeping registered and its false events.
    """
    import json

    from .._codec import clean_json
    from ..eval.bookkeeping import SequenceEvaluation, evaluate_sequence, truth_analyzer
    from ..synth.sequence import render_sequence
    from .synth import parse_size

    wh = parse_size(size)
    est = None
    if not truth:
        if threads:
            import torch

            torch.set_num_threads(int(threads))
        from ..pipeline import StateEstimator

        est = StateEstimator()
    ev = SequenceEvaluation()
    for k in range(sequences):
        frames = render_sequence(seed + k, size=wh, cloud=not truth)
        evaluate_sequence(frames, truth_analyzer(seed + k) if truth else None, estimator=est, result=ev)
    if as_json:
        typer.echo(json.dumps(clean_json(ev.to_dict()), allow_nan=False))
        return
    tot = ev.totals()
    typer.echo(f"{sequences} sequences (seeds {seed}..{seed + sequences - 1}, {size}, "
               f"{'exact detections' if truth else 'shipped models'}):")
    typer.echo(f"{'event':<24}{'truth':>7}{'observable':>12}{'registered':>12}{'recall':>8}{'false':>7}"
               f"{'false (parts, screws)':>23}")
    for kind in ("removed", "added", "moved", "unchanged", "action_failed"):
        t = tot[kind]
        rec = "-" if t["observable"] == 0 else f"{t['recall']:.2f}"
        typer.echo(f"{kind:<24}{t['truth']:>7}{t['observable']:>12}{t['registered']:>12}{rec:>8}{t['false']:>7}"
                   f"{t['false_parts_screws']:>23}")
    u = tot["unchanged_parts_screws"]
    typer.echo(f"{'unchanged (parts, screws)':<24}{u['truth']:>7}{u['truth']:>12}{u['registered']:>12}"
               f"{(u['recall'] if u['truth'] else float('nan')):>8.2f}")
    typer.echo("observable: the entity was detected in the look(s) the event needs; false: registered "
               "changes that match no truth event")
