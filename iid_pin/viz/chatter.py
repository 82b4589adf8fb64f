"""Chattering of predicted muscle activity: does f/N move like a muscle or flip from point to point?

Per muscle, over the whole result (the push-off, for a jump):
- total variation TV = Σ_k |r_{k+1} − r_k| of r = f/N;
- the smooth reference TV_s = |max r − r_0| + |max r − r_end|: the least variation of any profile with the
  same start, peak and end (one rise, one fall), so TV / TV_s = 1 for a smooth unimodal profile and grows with
  every extra up-and-down;
- alternations: zig-zags, i.e. three consecutive steps up-down-up or down-up-down, each larger than
  ``threshold`` — the point-to-point flipping a real muscle cannot do (a single peak or dip is not one).
"""

from dataclasses import dataclass

import numpy as np

from iid_pin.result import muscle_ratio


@dataclass(frozen=True)
class Chatter:
    """Chattering measures of one muscle's f/N profile."""

    muscle: str
    total_variation: float
    smooth_variation: float
    alternations: int
    threshold: float = 0.02

    @property
    def ratio(self) -> float:
        """TV / TV_smooth (1 = smooth); NaN for a muscle whose f/N never rises by more than the threshold."""
        return self.total_variation / self.smooth_variation if self.smooth_variation > self.threshold else float("nan")


def profile_chatter(name: str, ratio: np.ndarray, threshold: float = 0.02) -> Chatter:
    """The chattering measures of one f/N profile (NaNs, from a zero strength, count as 0)."""
    r = np.nan_to_num(np.asarray(ratio, dtype=float))
    steps = np.diff(r)
    peak = float(np.max(r))
    smooth = abs(peak - r[0]) + abs(peak - r[-1])
    big = np.abs(steps) > threshold
    reversals = (np.sign(steps[1:]) != np.sign(steps[:-1])) & big[1:] & big[:-1]
    zigzags = reversals[1:] & reversals[:-1]
    return Chatter(name, float(np.sum(np.abs(steps))), float(smooth), int(np.sum(zigzags)), threshold)


def result_chatter(result, threshold: float = 0.02) -> list[Chatter]:
    """The chattering measures of every muscle of a result, from its f/N at the nodes."""
    ratio = muscle_ratio(result)
    return [profile_chatter(name, ratio[:, i], threshold) for i, name in enumerate(result.forces.muscles.names)]


def chatter_table(chatters: list[Chatter]) -> str:
    """A Markdown table: muscle, TV, smooth TV, ratio, alternations."""
    lines = ["| muscle | TV of f/N | smooth TV | ratio | alternations |", "|---|---:|---:|---:|---:|"]
    lines += [f"| {c.muscle} | {c.total_variation:.2f} | {c.smooth_variation:.2f} | {c.ratio:.2f} | {c.alternations} |"
              for c in chatters]
    return "\n".join(lines)
