"""Simulated operators (scripted, with human imperfection) and, later, learned policies."""

from bimanual_gym.policies.haptic_operator import (
    HapticOperator,
    HapticOperatorParams,
    sample_haptic_population,
)
from bimanual_gym.policies.human_model import OperatorParams, sample_population
from bimanual_gym.policies.scripted_operator import ScriptedOperator

__all__ = [
    "HapticOperator",
    "HapticOperatorParams",
    "OperatorParams",
    "ScriptedOperator",
    "sample_haptic_population",
    "sample_population",
]
