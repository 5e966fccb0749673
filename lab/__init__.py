"""The composition lab: the pixel game, its exact oracle, and the application around them.

Importing `lab` registers the gymnasium env `lab/Collect-v0` (single and batched):

    gymnasium.make("lab/Collect-v0", task="purple_circle", max_steps=1000)
    gymnasium.make_vec("lab/Collect-v0", num_envs=256, task="purple_circle")
"""

import gymnasium

ENV_ID = "lab/Collect-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        ENV_ID,
        entry_point="lab.collect_env:CollectEnv",
        vector_entry_point="lab.collect_vector_env:CollectVectorEnv",
    )
