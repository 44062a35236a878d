"""The runtime above the agents: the in-process message bus (env.py) and its runner, the batched
training path (vec_env.py, flat_env.py), the inbox and emulated links the nodes put their agent
behind, traces, and what only the centralised trainer sees (centralised.py)."""
