"""What a task's ``evaluate`` returns (the env's ``TaskStep``) and the reward terms of an
episode's end, the same for every task."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class StepOutcome:
    """What a task's ``evaluate`` returns (the env's ``TaskStep``)."""

    reward_terms: dict[str, float]
    success: bool
    failure: str | None


OUTCOME_REWARD = 10.0  # the episode's end: + on success, - on any failure


def outcome_terms(success: bool, failure: str | None) -> dict[str, float]:
    """The reward terms of an episode's end, the same for every task."""
    return {
        "success": OUTCOME_REWARD if success else 0.0,
        "failure": -OUTCOME_REWARD if failure is not None else 0.0,
    }
