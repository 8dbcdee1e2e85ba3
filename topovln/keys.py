"""Every tensordict key topovln uses, in one place, with its dtype and per-env shape.

Modules talk to each other only through these keys (declared as ``in_keys`` / ``out_keys``), so a
recipe can swap one module for another that reads and writes the same keys. Shapes are per env
(or per sample); batches add leading dims. ``Kmax`` is the plan axis, ``Nmax`` / ``Emax`` the
padded node / edge axes of a map, ``L`` the instruction length.
"""

# --- observations the agent may use ----------------------------------------------------------
OBS_RGB = ("obs", "rgb")  # uint8 [H, W, 3], panorama in the fixed global orientation
OBS_DEPTH = ("obs", "depth")  # float32 [H, W, 1], metres
OBS_SEMANTIC = ("obs", "semantic")  # int64 [H, W], category id (optional channel)
OBS_HEADING = ("obs", "heading")  # float32 [1], radians counter-clockwise from world +x

# --- privileged state (experts and metrics only, never a policy input) -----------------------
STATE_POSITION = ("state", "position")  # float32 [2], metres, world x, y
STATE_HEADING = ("state", "heading")  # float32 [1], radians
COLLISION = "collision"  # bool [1]: the last FORWARD was blocked

ACTION = "action"  # int64 []: STOP=0, FORWARD=1, TURN_LEFT=2, TURN_RIGHT=3
REWARD = "reward"  # float32 [1]
DONE = "done"  # bool [1]
TERMINATED = "terminated"  # bool [1]: ended by STOP
TRUNCATED = "truncated"  # bool [1]: ended by the step limit

# --- topological map (padded to Nmax nodes / Emax edges) -------------------------------------
MAP_NODE_FEAT = ("map", "node_feat")  # float32 [Nmax, F], the planner's node features
MAP_NODE_PANO = ("map", "node_pano")  # float32 [Nmax, H, W, 4]: RGB / 255, depth / depth_scale
MAP_ID = ("map", "id")  # int64 [1], the map's id (its house seed): NodePanoramaBank rows
MAP_EDGE_INDEX = ("map", "edge_index")  # int64 [Emax, 2], (source, target) node ids
MAP_EDGE_CAT = ("map", "edge_cat")  # int64 [Emax], 0..23 (8 directions x 3 distance bins)
MAP_NODE_MASK = ("map", "node_mask")  # bool [Nmax], True for real nodes
MAP_EDGE_MASK = ("map", "edge_mask")  # bool [Emax], True for real edges

# --- language: text travels as an integer episode id, tokens as padded int64 ------------------
INSTR_TOKENS = ("instr", "tokens")  # int64 [L], 0-padded vocabulary ids
INSTR_MASK = ("instr", "mask")  # bool [L], True for real tokens
EPISODE_ID = "episode_id"  # int64 [] (planner batches) / [1] (VLNEnv), the episode file's id

# --- plan and controller state ---------------------------------------------------------------
PLAN_START = ("plan", "start")  # int64 [], the map node the plan starts from
PLAN_NODES = ("plan", "nodes")  # int64 [Kmax], node ids, start first, -1 padded
PLAN_LENGTH = ("plan", "length")  # int64 [1], valid nodes of the plan (0: not planned yet)
PLAN_K = ("plan", "k")  # int64 [1], current subgoal index into the plan (1 at reset)
PLAN_PANO = ("plan", "pano")  # float32 [Kmax, H, W, 4], the plan's node panoramas
CTRL_PHI_LOGITS = ("ctrl", "phi_logits")  # float32 [24], C_high's waypoint sector logits
CTRL_PHI_BIASED = ("ctrl", "phi_biased")  # float32 [24], after the stubbornness bias
CTRL_RHO = ("ctrl", "rho")  # float32 [1], C_high's distance to the subgoal (m)
CTRL_PHI_PREV = ("ctrl", "phi_prev")  # int64 [1], argmax of the last biased phi (-1 at reset)
CTRL_BUMPS = ("ctrl", "bumps")  # int64 [24], forward steps each sector stays blocked (0 at reset)
CTRL_WALKED = ("ctrl", "walked")  # int64 [1], 1 where the last action was FORWARD (0 at reset)
# The controller state a task env carries from a step's input to its output: key -> (per-env
# shape, value at reset), all int64. ("plan", "k") is the plan's and each env declares it itself.
CONTROLLER_STATE = {CTRL_PHI_PREV: ((1,), -1), CTRL_BUMPS: ((24,), 0), CTRL_WALKED: ((1,), 0)}

# --- end-to-end agents' recurrent state (carried by the env: TensorDictPrimer) ----------------
E2E_STATE = ("e2e", "state")  # float32 [S, hidden], GRU states (zeros at reset)
E2E_PREV_ACTION = ("e2e", "prev_action")  # int64 [1], the last action taken (-1 at reset)
E2E_LOGITS = ("e2e", "logits")  # float32 [4], action logits

# --- expert labels computed from privileged state --------------------------------------------
EXPERT_ACTION = ("expert", "action")  # int64 [], the expert follower's action
EXPERT_PHI = ("expert", "phi")  # int64 [], waypoint sector (-1: plan finished)
EXPERT_RHO = ("expert", "rho")  # float32 [], path distance to the waypoint (m)
EXPERT_SUBGOAL = ("expert", "subgoal")  # int64 [], plan index the labels refer to
EXPERT_K = ("expert", "k")  # int64 [1], privileged localisation: first plan node not reached
EXPERT_PLAN = ("expert", "plan")  # int64 [T], ground-truth node path (planner training), -1 pad
# bool [N], the map nodes a plan may end at and succeed (grid distance to the goal below its
# radius; the path's last node always): planner training with goal_target="radius"
EXPERT_GOAL_NODES = ("expert", "goal_nodes")
# int64 [N, N], entry [i, j]: the node after i on the map's shortest path (by edge length) from
# node i to node j; j at i == j, -1 where j is unreachable or padded: recovery steps' targets
# (planner training with recovery_loss_weight > 0)
EXPERT_NEXT_HOP = ("expert", "next_hop")

# --- the task (privileged: experts, metrics and evaluation only) ------------------------------
TASK_KIND = ("task", "kind")  # int64 [1], index into the env's task kinds
TASK_SCENE = ("task", "scene")  # int64 [1], house seed
TASK_ID = ("task", "id")  # int64 [1], episode counter of the env (0 at the first reset)
TASK_PLAN_POSITIONS = ("task", "plan_positions")  # float32 [Kmax, 2], zero padded
TASK_PLAN_NODES = ("task", "plan_nodes")  # int64 [Kmax], map node ids, -1 padded
TASK_GOAL = ("task", "goal")  # float32 [2], world x, y of the episode's goal
TASK_GT_NODES = ("task", "gt_nodes")  # int64 [Kmax], the episode's ground-truth node path, -1 pad
TASK_EPISODE_INDEX = ("task", "episode_index")  # int64 [1], position of the episode in its split


def metric(name: str) -> tuple[str, str]:
    """Key of a running episode metric: ``("metrics", name)``, float32 []."""
    return ("metrics", name)
