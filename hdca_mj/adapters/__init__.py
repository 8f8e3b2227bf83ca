"""The suite and the agents for other loops: the dm_env policy, Gymnasium, PettingZoo, the viewer. Adapters never import the harness."""
