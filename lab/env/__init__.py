"""The game `lab/Collect-v0`: its rules and picture (`game`), one game as a gymnasium env
(`collect`), and N games stepped together in numpy (`vector`); registered at import."""

import gymnasium

ENV_ID = "lab/Collect-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        ENV_ID,
        entry_point="lab.env.collect:CollectEnv",
        vector_entry_point="lab.env.vector:CollectVectorEnv",
    )
