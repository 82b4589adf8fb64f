"""The decision vector as a table of named blocks: each block's symbol, bounds and starting guess, laid end to
end once, so that the warm start, the read-back and the guess patches find their values by name."""

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Block:
    """One named run of decision variables: ``group`` (trajectory, duration, spline, dependent, element, goal,
    parameters) and ``name`` within it; ``labels`` name single entries (the parameters)."""

    group: str
    name: str
    symbol: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray
    labels: tuple = ()


def block(group: str, name: str, symbol, lower, upper, guess, labels=()) -> Block:
    """A Block with its bounds and guess flattened to float vectors."""
    flat = [np.asarray(v, float).ravel() for v in (lower, upper, guess)]
    return Block(group, name, symbol, *flat, tuple(labels))


@dataclass(frozen=True)
class VariableLayout:
    """The blocks in their order in x, and x, its bounds and its starting guess stacked from them."""

    blocks: tuple
    slices: dict                 # (group, name) -> slice in x
    x: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray

    @classmethod
    def of(cls, blocks) -> "VariableLayout":
        """Lay ``blocks`` end to end in the given order."""
        blocks = tuple(blocks)
        slices, offset = {}, 0
        for b in blocks:
            assert (b.group, b.name) not in slices, f"block {b.group} {b.name!r} twice"
            slices[(b.group, b.name)] = slice(offset, offset + b.lower.size)
            offset += b.lower.size
        return cls(blocks, slices, ca.vertcat(*[b.symbol for b in blocks]),
                   *(np.concatenate([getattr(b, f) for b in blocks]) for f in ("lower", "upper", "guess")))

    def slice(self, group: str, name: str = "") -> slice:
        return self.slices[(group, name)]

    def group(self, group: str) -> dict:
        """name -> slice of every block of ``group``, in x's order."""
        return {name: s for (g, name), s in self.slices.items() if g == group}

    def index(self, group: str, label: str, name: str = "") -> int:
        """The position in x of the entry ``label`` of a labelled block."""
        b = next(b for b in self.blocks if (b.group, b.name) == (group, name))
        return self.slice(group, name).start + b.labels.index(label)

    def labels(self, group: str, name: str = "") -> tuple:
        return next(b.labels for b in self.blocks if (b.group, b.name) == (group, name))

    def entries(self, x: np.ndarray, group: str, name: str = "") -> dict:
        """label -> value in ``x`` of a labelled block."""
        values = np.asarray(x)[self.slice(group, name)]
        return {label: float(v) for label, v in zip(self.labels(group, name), values)}

    def with_guess(self, group: str, values: np.ndarray, name: str = "") -> "VariableLayout":
        """The layout with the guess of one block replaced by ``values``, clipped to its bounds."""
        s = self.slice(group, name)
        guess = self.guess.copy()
        guess[s] = np.clip(values, self.lower[s], self.upper[s])
        return replace(self, guess=guess)
