"""Multi-agent particle environments in pure JAX (no algorithm knowledge here)."""
from jaxmarl_pe.envs.base import MAX_STEPS, VARIANTS, Group, MPEEnv, State
from jaxmarl_pe.envs.registry import SCENARIOS, make, scenario_arguments

__all__ = ["MAX_STEPS", "VARIANTS", "Group", "MPEEnv", "State", "SCENARIOS", "make", "scenario_arguments"]
