"""The end-to-end agents' pieces: the egocentric view, step-by-step acting that matches
whole-episode training, the inflection-weighted loss, and the agent file."""

from __future__ import annotations

import math

import pytest
import torch

from topovln.modules.controller import ControllerConfig, HighLevelController
from topovln.modules.controller.checkpoint import save_controller
from topovln.modules.e2e import (
    E2EConfig,
    E2ELoss,
    build_e2e_model,
    egocentric_view,
    inflection_weights,
    load_e2e,
    save_e2e,
)


def column_panorama(width: int = 96) -> tuple[torch.Tensor, torch.Tensor]:
    """RGB whose red channel is the column index; depth 1 m."""
    cols = torch.arange(width, dtype=torch.uint8)
    rgb = torch.zeros(1, 8, width, 3, dtype=torch.uint8)
    rgb[..., 0] = cols
    return rgb, torch.ones(1, 8, width, 1)


@pytest.mark.parametrize("yaw_deg, centre", [(0, 0), (90, 72), (-90, 24), (180, 48), (15, 92)])
def test_the_view_is_the_front_quarter_by_the_heading(yaw_deg, centre):
    rgb, depth = column_panorama()
    heading = torch.tensor([[math.radians(yaw_deg)]])
    view = egocentric_view(rgb, depth, heading, depth_scale=10.0)
    assert view.shape == (1, 8, 24, 4)
    cols = (view[0, 0, :, 0] * 255).round().long()
    # Left to right: the agent's left (higher yaw = lower column) first, centre at index 12.
    assert cols.tolist() == [(centre + d) % 96 for d in range(-12, 12)]
    assert torch.allclose(view[..., 3], torch.full_like(view[..., 3], 0.1))


@pytest.mark.parametrize("variant", ["seq2seq", "cma"])
def test_acting_step_by_step_matches_the_whole_episode(variant):
    torch.manual_seed(0)
    cfg = E2EConfig.preset("cpu", variant=variant, vocab_size=40)
    model = build_e2e_model(cfg).eval()
    tokens = torch.randint(1, 40, (3, 11))
    tokens[0, 6:] = 0
    view = torch.rand(3, 6, 32, 24, 4)
    prev = torch.randint(-1, 4, (3, 6))
    zero = torch.zeros(3, cfg.state_layers, cfg.hidden)
    with torch.no_grad():
        whole, final = model(view, tokens, prev, zero)
        state, steps = zero, []
        for t in range(6):
            logits, state = model(view[:, t : t + 1], tokens, prev[:, t : t + 1], state)
            steps.append(logits)
    torch.testing.assert_close(torch.cat(steps, 1), whole, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(state, final, atol=1e-5, rtol=1e-4)
    assert whole.shape == (3, 6, 4)


def test_inflection_weights_mark_where_the_expert_changes_its_action():
    expert = torch.tensor([[1, 1, 2, 2, 1, 0]])
    assert inflection_weights(expert, 3.2).tolist() == [pytest.approx([3.2, 1, 3.2, 1, 3.2, 3.2])]


def test_the_loss_ignores_padding_and_trains():
    torch.manual_seed(0)
    cfg = E2EConfig.preset("cpu", vocab_size=20, inflection_weight=1.0)
    model = build_e2e_model(cfg)
    loss_fn = E2ELoss(model, cfg)
    view, tokens = torch.rand(2, 5, 32, 24, 4), torch.randint(1, 20, (2, 4))
    prev = torch.full((2, 5), -1)
    expert = torch.tensor([[1, 1, 3, 0, -1], [2, 0, -1, -1, -1]])
    mask = expert >= 0
    out = loss_fn(view, tokens, prev, expert, mask)
    garbage = expert.masked_fill(~mask, 3)  # labels under the mask change nothing
    assert torch.equal(out["loss"], loss_fn(view, tokens, prev, garbage, mask)["loss"])
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    for _ in range(30):
        out = loss_fn(view, tokens, prev, expert, mask)
        opt.zero_grad()
        out["loss"].backward()
        opt.step()
    assert float(out["accuracy"]) == 1.0


def test_the_agent_file_round_trips_and_rejects_other_files(tmp_path):
    cfg = E2EConfig.preset("cpu", variant="cma", vocab_size=30)
    model = build_e2e_model(cfg).eval()
    path = save_e2e(tmp_path / "cma.pt", cfg, model, {"vocab_digest": "abc"})
    loaded_cfg, loaded, meta = load_e2e(path)
    assert loaded_cfg == cfg and meta == {"vocab_digest": "abc"} and not loaded.training
    for a, b in zip(model.state_dict().values(), loaded.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    ccfg = ControllerConfig.preset("cpu", pano_height=16, pano_width=48)
    other = save_controller(tmp_path / "c.pt", ccfg, HighLevelController(ccfg))
    with pytest.raises(ValueError, match="not a topovln end-to-end agent checkpoint"):
        load_e2e(other)
    with pytest.raises(FileNotFoundError, match="no such end-to-end agent checkpoint"):
        load_e2e(tmp_path / "missing.pt")


def test_bad_configs_name_the_field():
    with pytest.raises(ValueError, match="E2EConfig.variant='lstm'"):
        E2EConfig(variant="lstm")
    with pytest.raises(ValueError, match="E2EConfig.pano_width=90"):
        E2EConfig(pano_width=90)
    with pytest.raises(ValueError, match="stride-2 convolutions need a view of at least"):
        E2EConfig.preset("cpu", pano_height=4)
