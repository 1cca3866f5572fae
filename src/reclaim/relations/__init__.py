"""Relations: predicates (geometric rules between entities) and affordances (actions)."""

from __future__ import annotations

from ..config import RelationsConfig
from ..scene import Scene
from .affordances import derive_affordances
from .predicates import PredicateContext, derive_predicates, gap_rim_contacts, predicate_set

__all__ = ["derive", "derive_predicates", "derive_affordances", "PredicateContext", "gap_rim_contacts", "predicate_set"]


def derive(scene: Scene, *, config: RelationsConfig | None = None, context: PredicateContext | None = None) -> Scene:
    """A copy of ``scene`` with its predicates and affordances derived."""
    preds = derive_predicates(scene, config=config, context=context)
    return scene.replace(predicates=preds, affordances=derive_affordances(scene, preds))
