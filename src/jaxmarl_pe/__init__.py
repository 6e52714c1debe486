"""jaxmarl_pe: MADDPG (Lowe et al., NIPS 2017) and its multi-agent particle environments in JAX."""
from jaxmarl_pe import runtime

runtime.apply_defaults()  # XLA flags, before anything starts JAX's backend (see jaxmarl_pe.runtime)

# noqa: E402 below: the flags must be set before the envs import anything that could start the backend.
from jaxmarl_pe.envs import SCENARIOS, VARIANTS, make  # noqa: E402

__all__ = ["SCENARIOS", "VARIANTS", "make"]
__version__ = "0.1.0"
