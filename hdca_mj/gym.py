"""The public path of the Gymnasium adapter, `import hdca_mj.gym`; the code lives in
`hdca_mj.adapters.gym`. Importing it registers the ids with Gymnasium; without importing it,
`gymnasium.make("hdca_mj.gym:hdca_mj/courier-errands-v0")` does (Gymnasium 1.x has no
plugin entry points: its "module:id" form imports the module first)."""
from hdca_mj.adapters.gym import (ENV_IDS, ERRAND_BONUS, TIME_COST_PER_S,  # noqa: F401
                                  HDCAGymPolicy, gym_id, make, observation_bounds, register)

__all__ = ["ENV_IDS", "ERRAND_BONUS", "HDCAGymPolicy", "TIME_COST_PER_S", "gym_id", "make",
           "observation_bounds", "register"]
