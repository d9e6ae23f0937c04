"""Read the contact sequence off a solution: which legs move and which carry load in each round.

The name ("3-3", "2-2-2") counts the legs that actually move in each round (travel above the move
threshold), as the domain notes require; rounds in which nothing moves are left out of the name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ContactSequence", "contact_sequence"]


@dataclass(frozen=True)
class ContactSequence:
    name: str  # "3-3"
    lifted: tuple[tuple[str, ...], ...]  # per round 1..M: legs that move
    loaded: tuple[tuple[str, ...], ...]  # per round 0..M: legs carrying load
    surfaces: tuple[tuple[str | None, ...], ...]  # per round 0..M, per leg: surface carrying its load

    @property
    def min_support(self) -> int:
        return min(len(x) for x in self.loaded[1:]) if len(self.loaded) > 1 else len(self.loaded[0])

    def tipping_rounds(self) -> list[int]:
        """Rounds held by two legs or fewer: point toes can tip there (the paper's hardware did)."""
        return [j for j, legs in enumerate(self.loaded) if j > 0 and len(legs) <= 2]


def contact_sequence(legs: list[str], surface_names: list[str], p: np.ndarray, fn: np.ndarray,
                     *, force_threshold: float, move_threshold: float) -> ContactSequence:
    """``p`` (M+1, N, 3) toe positions [m]; ``fn`` (M+1, N, S) normal forces in units of m·g."""
    M1 = p.shape[0]
    lifted = []
    for j in range(1, M1):
        moved = np.linalg.norm(p[j] - p[j - 1], axis=1) > move_threshold
        lifted.append(tuple(leg for leg, m in zip(legs, moved) if m))
    loaded, surfaces = [], []
    for j in range(M1):
        tot = fn[j].sum(axis=1)
        loaded.append(tuple(leg for leg, f in zip(legs, tot) if f > force_threshold))
        surfaces.append(tuple(surface_names[int(np.argmax(fn[j, i]))] if tot[i] > force_threshold else None
                              for i in range(len(legs))))
    name = "-".join(str(len(x)) for x in lifted if x) or "0"
    return ContactSequence(name, tuple(lifted), tuple(loaded), tuple(surfaces))
