import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from topovln import keys
from topovln.envs import EnvPoolConfig, NavEnv, NavEnvConfig, make_batched_env
from topovln.sim import PanoramaConfig, SimConfig

SMALL = NavEnvConfig(sim=SimConfig(pano=PanoramaConfig(height=16, width=48)), max_steps=30)


@pytest.fixture(scope="module")
def env():
    env = NavEnv(scene_seed=2, config=SMALL, seed=0)
    yield env
    env.close()


def test_specs_and_rollout(env):
    check_env_specs(env)
    td = env.rollout(40, break_when_any_done=False)
    assert td["next", "obs", "rgb"].shape[-3:] == (16, 48, 3)
    assert td["next", "obs", "rgb"].dtype == torch.uint8
    assert td["next", "obs", "depth"].dtype == torch.float32
    # Episodes are truncated at max_steps unless STOP ended them first.
    assert not td["next", "truncated"][:29].any() or td["next", "terminated"].any()


def test_turns_keep_the_panorama_and_forward_moves(env):
    td = env.reset()
    renders = env.sim.renders
    td.set(keys.ACTION, torch.tensor(2))
    out = env.step(td)["next"]
    assert env.sim.renders == renders  # a turn needs no new render
    torch.testing.assert_close(out["obs", "rgb"], td["obs", "rgb"])
    assert torch.isclose(
        out["obs", "heading"], (td["obs", "heading"] + np.pi / 12) % (2 * np.pi), atol=1e-5
    ).all()


def test_reset_to_a_given_pose(env):
    xy = env.grid.sample_navigable(np.random.default_rng(3), 1)[0]
    pose = TensorDict(
        {
            ("state", "position"): torch.tensor(xy, dtype=torch.float32),
            ("state", "heading"): torch.tensor([np.pi / 2]),
        },
        [],
    )
    td = env.reset(pose)
    np.testing.assert_allclose(td["state", "position"].numpy(), xy, atol=1e-5)
    assert td["obs", "heading"].item() == pytest.approx(np.pi / 2)


def test_bad_input_names_the_problem(env):
    wall = env.house.walls[0]
    pose = TensorDict({("state", "position"): torch.tensor([wall.x, wall.y])}, [])
    with pytest.raises(ValueError, match="not navigable"):
        env.reset(pose)
    xy = env.grid.sample_navigable(np.random.default_rng(0), 1)[0]
    with pytest.raises(ValueError, match="multiple of 15"):
        env.reset(
            TensorDict(
                {
                    ("state", "position"): torch.tensor(xy),
                    ("state", "heading"): torch.tensor([0.1]),
                },
                [],
            )
        )
    td = env.reset()
    td.set(keys.ACTION, torch.tensor(7))
    with pytest.raises(ValueError, match="action 7 out of range"):
        env.step(td)
    with pytest.raises(ValueError, match="exactly one of"):
        NavEnv()


def test_same_seed_same_episode():
    a = NavEnv(scene_seed=1, config=SMALL, seed=5)
    b = NavEnv(scene_seed=1, config=SMALL, seed=5)
    torch.manual_seed(0)  # the random actions of rollout() come from torch's generator
    ta = a.rollout(5, break_when_any_done=False)
    torch.manual_seed(0)
    tb = b.rollout(5, break_when_any_done=False)
    torch.testing.assert_close(ta["next", "obs", "rgb"], tb["next", "obs", "rgb"])
    torch.testing.assert_close(ta["next", "state", "position"], tb["next", "state", "position"])


def test_parallel_env_specs():
    penv = make_batched_env(
        NavEnv, EnvPoolConfig(scene_seeds=(0, 1), workers=2), config=SMALL, seed=0
    )
    try:
        check_env_specs(penv)
        td = penv.rollout(5, break_when_any_done=False)
        assert td.shape == (2, 5)
        # Two houses: the two workers see different panoramas.
        assert not torch.equal(td["obs", "rgb"][0, 0], td["obs", "rgb"][1, 0])
    finally:
        penv.close()
