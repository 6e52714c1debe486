"""jaxmarl_pe: MADDPG (Lowe et al., NIPS 2017) and its multi-agent particle environments in JAX."""
from jaxmarl_pe.envs import SCENARIOS, VARIANTS, make

__all__ = ["SCENARIOS", "VARIANTS", "make"]
__version__ = "0.1.0"
