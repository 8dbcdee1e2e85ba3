"""Every tensordict key topovln uses, in one place.

Modules talk to each other only through these keys (declared as ``in_keys`` / ``out_keys``), so a
recipe can swap one module for another that reads and writes the same keys.
"""

# Observations the agent may use.
OBS_RGB = ("obs", "rgb")  # uint8 [..., H, W, 3], fixed global orientation
OBS_DEPTH = ("obs", "depth")  # float32 metres [..., H, W, 1]
OBS_SEMANTIC = ("obs", "semantic")  # int64 category id [..., H, W] (optional channel)
OBS_HEADING = ("obs", "heading")  # float32 radians [..., 1], counter-clockwise from world +x

# Privileged state (experts and metrics only, never a policy input).
STATE_POSITION = ("state", "position")  # float32 metres [..., 2], world x, y
STATE_HEADING = ("state", "heading")  # float32 radians [..., 1]
COLLISION = "collision"  # bool [..., 1]

ACTION = "action"
REWARD = "reward"
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"

# Topological map.
MAP_NODE_FEAT = ("map", "node_feat")
MAP_NODE_PANO = ("map", "node_pano")
MAP_EDGE_INDEX = ("map", "edge_index")
MAP_EDGE_CAT = ("map", "edge_cat")
MAP_NODE_MASK = ("map", "node_mask")
MAP_EDGE_MASK = ("map", "edge_mask")

# Language: text travels as an integer episode id, tokens as padded int64.
INSTR_TOKENS = ("instr", "tokens")
INSTR_MASK = ("instr", "mask")
EPISODE_ID = "episode_id"

# Plan and controller state.
PLAN_NODES = ("plan", "nodes")
PLAN_LENGTH = ("plan", "length")
PLAN_K = ("plan", "k")
PLAN_PANO = ("plan", "pano")  # the plan's node panoramas
CTRL_PHI_LOGITS = ("ctrl", "phi_logits")
CTRL_PHI_BIASED = ("ctrl", "phi_biased")
CTRL_RHO = ("ctrl", "rho")
CTRL_PHI_PREV = ("ctrl", "phi_prev")

# Expert labels computed from privileged state.
EXPERT_ACTION = ("expert", "action")
EXPERT_PHI = ("expert", "phi")
EXPERT_RHO = ("expert", "rho")
