"""The controller policy (Algorithm 1 as a TensorDictSequential) and DAgger mixing.

C_high is replaced by a test double that reads the plan node id painted into o_k (and o_{k-1}) and
returns the (phi_logits, rho) the test assigned to that node, so every branch of the localisation
logic is driven by known values.
"""

from __future__ import annotations

import math
import pickle
from dataclasses import replace

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import get_primers_from_module

from topovln.envs.nav import NavEnvConfig
from topovln.keys import (
    ACTION,
    COLLISION,
    CTRL_BUMPS,
    CTRL_PHI_BIASED,
    CTRL_PHI_LOGITS,
    CTRL_PHI_PREV,
    CTRL_RHO,
    CTRL_WALKED,
    EXPERT_ACTION,
    OBS_DEPTH,
    OBS_HEADING,
    OBS_RGB,
    PLAN_K,
    PLAN_LENGTH,
    PLAN_PANO,
)
from topovln.language.vocab import Vocab
from topovln.modules.controller import ControllerConfig, HighLevelController
from topovln.policies import (
    DaggerMixing,
    build_controller_policy,
    dagger_policy,
    with_env_geometry,
)
from topovln.sim import SimConfig
from topovln.sim.kinematics import Action
from topovln.sim.rig import PanoramaConfig
from topovln.world.geometry import SECTOR_RAD, TURN_RAD

H, W, K_MAX = 2, 24, 5
FAR = 2.0  # rho above the threshold d = 0.5
NEAR = 0.2
CFG = ControllerConfig.preset("cpu", max_advances=2, localisation_threshold=0.5)


class StubHigh(nn.Module):
    """C_high test double: node id = value painted in a panorama; outputs looked up per node."""

    def __init__(self, logits: torch.Tensor, rho: torch.Tensor):
        super().__init__()
        self.logits, self.rho = logits, rho
        self.calls: list[tuple[list[int], list[int]]] = []

    def forward(self, o_prev, o_curr, o_k):
        prev, node = (o[:, 0, 0, 0].round().long() for o in (o_prev, o_k))
        self.calls.append((prev.tolist(), node.tolist()))
        return self.logits[node], self.rho[node][:, None]


def node_id(env: int, node: int) -> int:
    return env * K_MAX + node


def stub(n_envs: int, phi: dict[int, int] | None = None, rho: dict[int, float] | None = None):
    """Every node aims at sector 0 from FAR unless ``phi`` / ``rho`` (by node id) say otherwise."""
    logits = torch.zeros(n_envs * K_MAX, 24)
    logits[:, 0] = 4.0
    for node, sector in (phi or {}).items():
        logits[node] = 0.0
        logits[node, sector] = 4.0
    rho_t = torch.full((n_envs * K_MAX,), FAR)
    for node, value in (rho or {}).items():
        rho_t[node] = value
    return StubHigh(logits, rho_t)


def plan_pano(n_envs: int) -> torch.Tensor:
    ids = torch.arange(n_envs * K_MAX, dtype=torch.float32).reshape(n_envs, K_MAX, 1, 1, 1)
    return ids.expand(n_envs, K_MAX, H, W, 4).clone()


def step_td(k, length, phi_prev=None, heading_sector=None) -> TensorDict:
    n = len(k)
    phi_prev = [-1] * n if phi_prev is None else phi_prev
    heading = [0] * n if heading_sector is None else heading_sector
    return TensorDict(
        {
            OBS_RGB: torch.zeros(n, H, W, 3, dtype=torch.uint8),
            OBS_DEPTH: torch.ones(n, H, W, 1),
            OBS_HEADING: torch.tensor(heading, dtype=torch.float32)[:, None] * SECTOR_RAD,
            PLAN_PANO: plan_pano(n),
            PLAN_LENGTH: torch.tensor(length)[:, None],
            PLAN_K: torch.tensor(k)[:, None],
            CTRL_PHI_PREV: torch.tensor(phi_prev)[:, None],
        },
        batch_size=[n],
    )


def run(policy, td):
    with torch.no_grad():
        return policy(td)


# --- localisation and acting ------------------------------------------------------------------


def test_gathers_each_envs_own_subgoal_and_acts_towards_it():
    c_high = stub(3, phi={node_id(0, 1): 0, node_id(1, 2): 3, node_id(2, 3): 20})
    out = run(build_controller_policy(CFG, c_high), step_td(k=[1, 2, 3], length=[4, 4, 4]))
    assert c_high.calls == [([0, 6, 12], [1, 7, 13])]
    assert out[PLAN_K].squeeze(-1).tolist() == [1, 2, 3]
    assert out[ACTION].tolist() == [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    assert out[CTRL_PHI_PREV].squeeze(-1).tolist() == [0, 3, 20]
    assert out[CTRL_RHO].shape == (3, 1) and out[CTRL_PHI_LOGITS].shape == (3, 24)
    torch.testing.assert_close(out[CTRL_PHI_BIASED].sum(-1), torch.ones(3))


def test_advances_k_when_rho_is_within_d_and_reevaluates_in_the_same_step():
    c_high = stub(2, phi={node_id(0, 2): 5}, rho={node_id(0, 1): NEAR})
    out = run(build_controller_policy(CFG, c_high), step_td(k=[1, 1], length=[4, 4]))
    # Both envs evaluated, then only env 0 with its next subgoal (o_{k-1} = node 1, o_k = node 2).
    assert c_high.calls == [([0, 5], [1, 6]), ([1], [2])]
    assert out[PLAN_K].squeeze(-1).tolist() == [2, 1]
    assert out[CTRL_RHO].squeeze(-1).tolist() == [FAR, FAR]
    assert out[ACTION].tolist() == [Action.TURN_LEFT, Action.FORWARD]


def test_advances_at_most_max_advances_per_step():
    c_high = stub(1, rho={1: NEAR, 2: NEAR, 3: NEAR})
    policy = build_controller_policy(CFG, c_high)
    out = run(policy, step_td(k=[1], length=[5]))
    assert out[PLAN_K].item() == 3 and out[CTRL_RHO].item() == pytest.approx(NEAR)
    assert out[ACTION].item() == Action.FORWARD  # acts on node 3's waypoint this step
    assert run(policy, out)[PLAN_K].item() == 4  # and consumes it on the next
    still = run(
        build_controller_policy(ControllerConfig.preset("cpu", max_advances=0), c_high),
        step_td(k=[1], length=[5]),
    )
    assert still[PLAN_K].item() == 1


def test_emits_stop_when_the_last_subgoal_is_reached():
    c_high = stub(2, rho={node_id(0, 2): NEAR})
    policy = build_controller_policy(CFG, c_high)
    out = run(policy, step_td(k=[2, 2], length=[3, 4], phi_prev=[7, -1], heading_sector=[4, 4]))
    assert out[PLAN_K].squeeze(-1).tolist() == [3, 2]
    assert out[ACTION].tolist() == [Action.STOP, Action.TURN_RIGHT]
    assert out[CTRL_PHI_PREV].squeeze(-1).tolist() == [7, 0]  # finished: state left as it was
    c_high.calls.clear()
    again = run(policy, out)
    assert again[ACTION].tolist()[0] == Action.STOP and c_high.calls == [([6], [7])]


def test_a_single_node_plan_stops_at_once():
    c_high = stub(1)
    out = run(build_controller_policy(CFG, c_high), step_td(k=[1], length=[1]))
    assert out[ACTION].item() == Action.STOP and c_high.calls == []


def test_bias_uses_the_previous_direction():
    logits = torch.zeros(K_MAX, 24)
    logits[1, 5], logits[1, 17] = 4.0, 4.1
    c_high = StubHigh(logits, torch.full((K_MAX,), FAR))
    policy = build_controller_policy(CFG, c_high)
    assert run(policy, step_td(k=[1], length=[3]))[CTRL_PHI_PREV].item() == 17
    assert run(policy, step_td(k=[1], length=[3], phi_prev=[6]))[CTRL_PHI_PREV].item() == 5
    unbiased = build_controller_policy(ControllerConfig.preset("cpu", sigma2=None), c_high)
    assert run(unbiased, step_td(k=[1], length=[3], phi_prev=[6]))[CTRL_PHI_PREV].item() == 17


def test_batch_and_time_leading_dims_and_action_shape():
    td = step_td(k=[1, 2, 1, 3], length=[4, 4, 4, 4]).reshape(2, 2)
    c_high = stub(4, rho={node_id(2, 1): NEAR})
    policy = build_controller_policy(CFG, c_high, action_shape=(1,))
    out = run(policy, td)
    assert out[ACTION].shape == (2, 2, 1)
    assert out[PLAN_K].squeeze(-1).tolist() == [[1, 2], [2, 3]]
    assert out[CTRL_PHI_BIASED].shape == (2, 2, 24)


def test_rejects_inconsistent_plan_state():
    policy = build_controller_policy(CFG, stub(1))
    with pytest.raises(ValueError, match=r"must be in 1\.\.\('plan', 'length'\)"):
        run(policy, step_td(k=[0], length=[3]))
    with pytest.raises(ValueError, match=r"must be in 1\.\.5"):
        run(policy, step_td(k=[1], length=[6]))
    with pytest.raises(ValueError, match="must hold one action"):
        build_controller_policy(CFG, stub(1), action_shape=(2,))


def test_runs_the_real_high_level_controller():
    cfg = ControllerConfig.preset("cpu", pano_height=16, pano_width=48, embed_dim=32)
    with torch.random.fork_rng():
        torch.manual_seed(0)
        c_high = HighLevelController(cfg).eval()
    td = step_td(k=[1, 2], length=[3, 3])
    td[PLAN_PANO] = torch.rand(2, K_MAX, 16, 48, 4, generator=torch.Generator().manual_seed(0))
    td[OBS_RGB] = torch.zeros(2, 16, 48, 3, dtype=torch.uint8)
    td[OBS_DEPTH] = torch.ones(2, 16, 48, 1)
    out = run(build_controller_policy(cfg, c_high), td)
    assert torch.isfinite(out[CTRL_PHI_LOGITS]).all() and out[ACTION].shape == (2,)
    assert ((out[ACTION] >= 0) & (out[ACTION] <= 3)).all()


# --- state carried by a TorchRL env -----------------------------------------------------------


class TurningEnv(EnvBase):
    """Minimal batched env: a fixed plan, RGB-D observations, and the heading the turns change."""

    def __init__(self, n_envs: int):
        super().__init__(batch_size=torch.Size([n_envs]))
        b = (n_envs,)
        self.observation_spec = Composite(
            {
                OBS_RGB: Bounded(0, 255, shape=(*b, H, W, 3), dtype=torch.uint8),
                OBS_DEPTH: Unbounded(shape=(*b, H, W, 1)),
                OBS_HEADING: Unbounded(shape=(*b, 1)),
                PLAN_PANO: Unbounded(shape=(*b, K_MAX, H, W, 4)),
                PLAN_LENGTH: Unbounded(shape=(*b, 1), dtype=torch.int64),
            },
            shape=b,
        )
        self.action_spec = Categorical(4, shape=b)
        self.reward_spec = Unbounded(shape=(*b, 1))
        self.heading = torch.zeros(*b, 1)

    def _obs(self) -> TensorDict:
        n = self.batch_size[0]
        return TensorDict(
            {
                OBS_RGB: torch.zeros(n, H, W, 3, dtype=torch.uint8),
                OBS_DEPTH: torch.ones(n, H, W, 1),
                OBS_HEADING: self.heading.clone(),
                PLAN_PANO: plan_pano(n),
                PLAN_LENGTH: torch.full((n, 1), 3),
            },
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict):
        self.heading.zero_()
        td = self._obs()
        td["done"] = td["terminated"] = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return td

    def _step(self, tensordict):
        action = tensordict[ACTION]
        turn = (action == Action.TURN_LEFT).float() - (action == Action.TURN_RIGHT).float()
        self.heading += turn[:, None] * TURN_RAD
        td = self._obs()
        td["reward"] = torch.zeros(*self.batch_size, 1)
        td["done"] = td["terminated"] = (action == Action.STOP)[:, None]
        return td

    def _set_seed(self, seed):
        return None


def test_env_with_the_policys_primer_carries_k_and_phi_prev():
    c_high = stub(2, phi={node_id(0, 2): 2, node_id(1, 1): 22}, rho={node_id(0, 1): NEAR})
    policy = build_controller_policy(CFG, c_high)
    env = TransformedEnv(TurningEnv(2), get_primers_from_module(policy))
    check_env_specs(env)
    reset = env.reset()
    assert reset[PLAN_K].squeeze(-1).tolist() == [1, 1]
    assert reset[CTRL_PHI_PREV].squeeze(-1).tolist() == [-1, -1]
    assert reset[CTRL_BUMPS].shape == (2, 24) and not reset[CTRL_BUMPS].any()
    assert not reset[CTRL_WALKED].any()
    with torch.no_grad():
        traj = env.rollout(3, policy, auto_reset=False, tensordict=reset)
    assert traj[PLAN_K].squeeze(-1).tolist() == [[2, 2, 2], [1, 1, 1]]
    assert traj[("next", *PLAN_K)].squeeze(-1).tolist() == [[2, 2, 2], [1, 1, 1]]
    assert traj[("next", *CTRL_PHI_PREV)].squeeze(-1).tolist() == [[2, 2, 2], [22, 22, 22]]
    # Env 0 turns left twice to face sector 2 then walks; env 1 turns right to 22 then walks.
    assert traj[ACTION].tolist() == [[2, 2, 1], [3, 3, 1]]


def test_a_collector_registers_the_primer_and_carries_the_state():
    c_high = stub(2, phi={node_id(0, 2): 2, node_id(1, 1): 22}, rho={node_id(0, 1): NEAR})
    policy = build_controller_policy(CFG, c_high)
    collector = Collector(
        TurningEnv(2),
        policy,
        frames_per_batch=6,
        total_frames=6,
        auto_register_policy_transforms=True,
    )
    (batch,) = list(collector)
    collector.shutdown()
    assert batch[PLAN_K].squeeze(-1).tolist() == [[2, 2, 2], [1, 1, 1]]
    assert batch[ACTION].tolist() == [[2, 2, 1], [3, 3, 1]]


# --- DAgger mixing ----------------------------------------------------------------------------


def mixing_td(n: int, action_shape: tuple[int, ...] = ()) -> TensorDict:
    return TensorDict(
        {
            ACTION: torch.zeros(n, *action_shape, dtype=torch.int64),
            EXPERT_ACTION: torch.ones(n, *action_shape, dtype=torch.int64),
        },
        batch_size=[n],
    )


@pytest.mark.parametrize(("beta", "expected"), [(0.0, 0), (1.0, 1)])
def test_beta_zero_keeps_the_learner_and_one_takes_the_expert(beta, expected):
    mixing = DaggerMixing(beta=beta, seed=0)
    for _ in range(3):
        td = mixing_td(64)
        assert (mixing(td[ACTION], td[EXPERT_ACTION]) == expected).all()


def test_mixing_is_per_env_with_probability_beta_and_deterministic():
    a, b, other = DaggerMixing(0.3, seed=5), DaggerMixing(0.3, seed=5), DaggerMixing(0.3, seed=6)
    td = mixing_td(4000)
    out_a = [a(td[ACTION], td[EXPERT_ACTION]) for _ in range(2)]
    out_b = [b(td[ACTION], td[EXPERT_ACTION]) for _ in range(2)]
    assert all(torch.equal(x, y) for x, y in zip(out_a, out_b, strict=True))
    assert not torch.equal(out_a[0], out_a[1])
    assert not torch.equal(out_a[0], other(td[ACTION], td[EXPERT_ACTION]))
    assert abs(out_a[0].float().mean().item() - 0.3) < 0.03


def test_dagger_policy_mixes_the_controllers_action():
    mixing = DaggerMixing(1.0, seed=0, action_shape=(1,))
    policy = dagger_policy(build_controller_policy(CFG, stub(3), action_shape=(1,)), mixing)
    td = step_td(k=[1, 1, 1], length=[3, 3, 3])
    td[EXPERT_ACTION] = torch.full((3, 1), Action.TURN_RIGHT)
    assert run(policy, td.clone())[ACTION].squeeze(-1).tolist() == [Action.TURN_RIGHT] * 3
    mixing.set_beta(0.0)
    assert run(policy, td.clone())[ACTION].squeeze(-1).tolist() == [Action.FORWARD] * 3


def test_beta_is_a_buffer_that_ships_with_the_weights_and_pickles():
    mixing = DaggerMixing(0.5, seed=0)
    policy = dagger_policy(build_controller_policy(CFG, stub(1)), mixing)
    mixing.set_beta(0.25)
    weights = TensorDict.from_module(policy).flatten_keys(".")
    (beta_key,) = [key for key in weights.keys() if key.endswith("beta")]
    assert weights[beta_key].item() == 0.25
    clone = pickle.loads(pickle.dumps(policy))
    td = mixing_td(16)
    copied = clone[-1].module
    assert torch.equal(copied(td[ACTION], td[EXPERT_ACTION]), mixing(td[ACTION], td[EXPERT_ACTION]))
    with pytest.raises(ValueError, match=r"beta=1\.5 must be in \[0, 1\]"):
        mixing.set_beta(1.5)
    assert math.isclose(mixing.beta.item(), 0.25)


# --- the clearance C_low ------------------------------------------------------------------------


def test_clearance_c_low_reads_the_depth_and_steers_round_what_it_sees():
    cfg = replace(CFG, low_level="clearance")
    policy = build_controller_policy(cfg, stub(2))  # both aim at sector 0, the rest level
    assert OBS_DEPTH in policy.module[2].in_keys
    td = step_td(k=[1, 1], length=[3, 3])
    td[OBS_DEPTH][1, 1, 0] = 0.3  # env 1: something 0.28 m away (below the horizon) at yaw 0
    out = run(policy, td)
    # env 1: sectors 22-2 are blocked; 3 and 21 are the nearest free ones, phi' level: 3
    assert out[ACTION].tolist() == [Action.FORWARD, Action.TURN_LEFT]
    assert out[CTRL_PHI_PREV].squeeze(-1).tolist() == [0, 0]  # the bias still follows phi'


def test_clearance_memory_c_low_remembers_a_collision_in_the_carried_bumps():
    policy = build_controller_policy(replace(CFG, low_level="clearance_memory"), stub(2))
    assert [COLLISION, CTRL_BUMPS, CTRL_WALKED] == policy.module[2].in_keys[-3:]
    assert policy.module[2].out_keys == [ACTION, CTRL_BUMPS, CTRL_WALKED]
    td = step_td(k=[1, 1], length=[3, 3])
    td[OBS_DEPTH] = torch.full_like(td[OBS_DEPTH], 10.0)  # nothing in view
    td[COLLISION] = torch.tensor([[True], [False]])  # env 0's last FORWARD (along 0) collided
    td[CTRL_BUMPS] = torch.zeros(2, 24, dtype=torch.int64)
    td[CTRL_WALKED] = torch.tensor([[1], [1]])
    out = run(policy, td)
    assert out[ACTION].tolist() == [Action.TURN_LEFT, Action.FORWARD]
    assert out[CTRL_WALKED].squeeze(-1).tolist() == [0, 1]
    assert out[CTRL_BUMPS][0].nonzero().flatten().tolist() == [0] and not out[CTRL_BUMPS][1].any()
    assert out[CTRL_BUMPS][0, 0].item() == CFG.bump_memory


def test_env_geometry_reaches_the_clearance_c_low():
    nav = NavEnvConfig(
        sim=SimConfig(pano=PanoramaConfig(camera_height=1.0, vertical_fov_deg=80.0)),
        agent_radius=0.2,
    )
    cfg = with_env_geometry(CFG, nav, "clearance")
    assert (cfg.low_level, cfg.camera_height, cfg.vertical_fov_deg, cfg.body_radius) == (
        "clearance",
        1.0,
        80.0,
        0.2,
    )
    assert with_env_geometry(CFG, nav).low_level == CFG.low_level
    # The VLN env builds its rig from these defaults (evaluate/vln.py), so they must agree.
    default = with_env_geometry(ControllerConfig(), NavEnvConfig())
    assert default == ControllerConfig()


def test_a_recipe_picks_the_clearance_c_low_and_rotation_ensemble_of_a_learned_controller(
    tmp_path,
):
    from topovln.modules.controller import ClearanceController, RotationEnsemble
    from topovln.modules.controller.checkpoint import save_controller
    from topovln.policies.registry import AgentContext, ControllerSpec, build_controller_component

    path = save_controller(tmp_path / "controller.pt", CFG, HighLevelController(CFG))
    ctx = AgentContext("ag", K_MAX, Vocab(("<pad>", "<unk>")))
    built = build_controller_component(
        ControllerSpec("learned", checkpoint=str(path), low_level="clearance"), ctx
    )
    assert built.label == "Learned (sigma2=3, clearance C_low)"
    assert isinstance(built.module.module[2].module, ClearanceController)
    plain = build_controller_component(ControllerSpec("learned", checkpoint=str(path)), ctx)
    assert plain.label == "Learned (sigma2=3)"
    with pytest.raises(ValueError, match="ControllerSpec.low_level='pid': expected one of"):
        ControllerSpec("learned", checkpoint=str(path), low_level="pid")
    assert not isinstance(plain.module.module[0].module.c_high, RotationEnsemble)
    spec = ControllerSpec(
        "learned", checkpoint=str(path), low_level="clearance", rotation_ensemble=8
    )
    ensembled = build_controller_component(spec, ctx)
    assert ensembled.label == "Learned (sigma2=3, clearance C_low, 8 rotations)"
    c_high = ensembled.module.module[0].module.c_high
    assert isinstance(c_high, RotationEnsemble) and len(c_high.shifts) == 8
    mirrored = build_controller_component(replace(spec, mirror_ensemble=True), ctx)
    assert mirrored.label == "Learned (sigma2=3, clearance C_low, 8 rotations, mirrored)"
    assert mirrored.module.module[0].module.c_high.mirrors == (False, True)
    with pytest.raises(ValueError, match="ControllerSpec.rotation_ensemble=5: must be an integer"):
        ControllerSpec("learned", checkpoint=str(path), rotation_ensemble=5)
