"""The controller's torch modules: config, circular encoder, heads, bias, C_low and the loss."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from topovln.modules.controller import (
    ClearanceController,
    ClearanceMemoryController,
    ClearanceMovedMemoryController,
    ControllerConfig,
    ControllerLoss,
    FacingController,
    HighLevelController,
    PanoramaEncoder,
    RotationEnsemble,
    StubbornnessBias,
    build_low_level,
    mirror_panoramas,
    mirror_sample,
    panorama_input,
    rotate_panoramas,
    rotate_sample,
)
from topovln.modules.controller.encoder import PanoConv2d, feature_map_size
from topovln.modules.controller.sectors import sector_distance, yaw_to_sector
from topovln.sim.kinematics import Action
from topovln.world import geometry

# A small panorama keeps these tests fast; the cpu preset's layers otherwise.
TINY = {"pano_height": 16, "pano_width": 48, "embed_dim": 32}


def seeded(seed: int, fn, *args):
    """Build a module with seeded parameter init, leaving the global torch RNG untouched."""
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        return fn(*args)


def random_panos(rng: np.random.Generator, *shape: int) -> torch.Tensor:
    return torch.from_numpy(rng.random(shape, dtype=np.float32))


# --- config -----------------------------------------------------------------------------------


def test_presets_construct_and_accept_overrides():
    assert ControllerConfig.preset("paper").embed_dim == 3584
    cfg = ControllerConfig.preset("cpu", sigma2=None, max_advances=0)
    assert (cfg.pano_height, cfg.pano_width, cfg.sigma2, cfg.max_advances) == (64, 192, None, 0)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("pano_width", 100, "multiple of 24"),
        ("pano_height", 0, "integer >= 1"),
        ("conv_kernels", (7, 5, 3), "one entry per conv stage"),
        ("sigma2", 0.0, "> 0 or None"),
        ("localisation_threshold", -1.0, "> 0"),
        ("low_level", "teleport", "expected one of"),
        ("max_advances", -1, "integer >= 0"),
        ("augment_rotation", 1, "True or False"),
        ("augment_mirror", "yes", "True or False"),
        ("mirror_ensemble", 0, "True or False"),
        ("rotation_ensemble", 5, "dividing 24"),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field, value, match):
    with pytest.raises(ValueError, match=f"ControllerConfig.{field}=.*{match}"):
        ControllerConfig.preset("cpu", **{field: value})


def test_preset_rejects_unknown_names():
    with pytest.raises(ValueError, match="unknown name 'gpu'"):
        ControllerConfig.preset("gpu")
    with pytest.raises(ValueError, match=r"unknown fields \['width'\]"):
        ControllerConfig.preset("cpu", width=3)


# --- encoder ----------------------------------------------------------------------------------


def test_cpu_encoder_output_shape_with_any_leading_dims():
    cfg = ControllerConfig.preset("cpu")
    enc = seeded(0, PanoramaEncoder, cfg).eval()
    x = random_panos(np.random.default_rng(0), 2, 3, cfg.pano_height, cfg.pano_width, 4)
    with torch.no_grad():
        assert enc(x).shape == (2, 3, cfg.embed_dim)
    assert enc.fc.in_features == 64 * 2 * 6  # 64 x 192 -> 2 x 6 map of 64 channels


def test_paper_encoder_runs_one_sample():
    cfg = ControllerConfig.preset("paper")
    enc = seeded(0, PanoramaEncoder, cfg).eval()
    x = random_panos(np.random.default_rng(0), 1, cfg.pano_height, cfg.pano_width, 4)
    with torch.no_grad():
        assert enc(x).shape == (1, 3584)


@pytest.mark.parametrize(("height", "width"), [(20, 72), (33, 120)])
def test_flatten_size_follows_the_configured_panorama(height, width):
    cfg = ControllerConfig.preset("cpu", pano_height=height, pano_width=width)
    enc = seeded(0, PanoramaEncoder, cfg).eval()
    x = torch.zeros(1, height, width, 4)
    with torch.no_grad():
        fmap = enc.features(x.permute(0, 3, 1, 2))
    assert tuple(fmap.shape[2:]) == feature_map_size(cfg)
    with torch.no_grad():
        assert enc(x).shape == (1, cfg.embed_dim)


def test_encoder_rejects_a_wrong_panorama_size():
    enc = PanoramaEncoder(ControllerConfig.preset("cpu"))
    with pytest.raises(ValueError, match=r"expected panoramas \[\.\.\., 64, 192, 4\]"):
        enc(torch.zeros(1, 64, 96, 4))


def test_circular_conv_wraps_the_width_but_not_the_height():
    conv = seeded(0, PanoConv2d, 1, 1, 3, 1)
    x = torch.zeros(1, 1, 8, 12)
    bump = x.clone()
    bump[0, 0, 4, 0] = 1.0  # column 0
    with torch.no_grad():
        diff = (conv(bump) - conv(x)).abs()[0, 0]
    assert diff[:, -1].sum() > 0, "column 0 must influence the last output column"
    assert diff[:, 2:-1].sum() == 0
    top = x.clone()
    top[0, 0, 0, 5] = 1.0  # first row
    with torch.no_grad():
        diff = (conv(top) - conv(x)).abs()[0, 0]
    assert diff[-1].sum() == 0, "rows must not wrap"


def test_encoder_features_are_rotation_equivariant():
    cfg = ControllerConfig.preset("cpu")
    enc = seeded(0, PanoramaEncoder, cfg).eval()
    x = random_panos(np.random.default_rng(1), 1, 4, cfg.pano_height, cfg.pano_width)
    # Total width stride of the cpu preset: 2 * 2 * 1 * 2 * 1 * 2 * 1 * 2 = 32 columns.
    with torch.no_grad():
        f = enc.features(x)
        f_rolled = enc.features(torch.roll(x, 32, dims=3))
    torch.testing.assert_close(f_rolled, torch.roll(f, 1, dims=3))


def test_panorama_input_normalises_rgb_and_depth():
    rgb = torch.full((2, 4, 24, 3), 255, dtype=torch.uint8)
    depth = torch.full((2, 4, 24, 1), 5.0)
    x = panorama_input(rgb, depth, depth_scale=10.0)
    assert x.shape == (2, 4, 24, 4) and x.dtype == torch.float32
    torch.testing.assert_close(x[..., :3], torch.ones(2, 4, 24, 3))
    torch.testing.assert_close(x[..., 3], torch.full((2, 4, 24), 0.5))
    with pytest.raises(ValueError, match="expected rgb"):
        panorama_input(rgb, depth[:, :2], 10.0)


# --- heads ------------------------------------------------------------------------------------


def test_high_level_controller_outputs():
    cfg = ControllerConfig.preset("cpu", **TINY)
    c_high = seeded(0, HighLevelController, cfg).eval()
    o = random_panos(np.random.default_rng(2), 3, 16, 48, 4)
    with torch.no_grad():
        phi_logits, rho = c_high(o, o.flip(0), o)
    assert phi_logits.shape == (3, 24) and rho.shape == (3, 1)
    assert c_high.classifier[0].in_features == 5 * 32 and c_high.regressor[0].in_features == 3 * 32
    with pytest.raises(ValueError, match="must share one shape"):
        c_high(o, o[:2], o)


# --- sectors, bias, C_low ---------------------------------------------------------------------


def test_torch_sector_helpers_match_geometry():
    yaws = np.linspace(-3 * math.pi, 3 * math.pi, 721)
    np.testing.assert_array_equal(
        yaw_to_sector(torch.from_numpy(yaws)).numpy(), geometry.yaw_to_sector(yaws)
    )
    a, b = np.meshgrid(np.arange(24), np.arange(24))
    np.testing.assert_array_equal(
        sector_distance(torch.from_numpy(a), torch.from_numpy(b)).numpy(),
        geometry.sector_distance(a, b),
    )


def logits_with_peaks(peaks: dict[int, float]) -> torch.Tensor:
    logits = torch.zeros(1, 24)
    for sector, value in peaks.items():
        logits[0, sector] = value
    return logits


def test_unbiased_and_no_previous_direction_are_the_softmax():
    logits = torch.randn(4, 24, generator=torch.Generator().manual_seed(0))
    expected = torch.softmax(logits, -1)
    torch.testing.assert_close(StubbornnessBias(None)(logits, torch.full((4, 1), 7)), expected)
    torch.testing.assert_close(StubbornnessBias(3.0)(logits, torch.full((4, 1), -1)), expected)


def test_bias_pulls_the_argmax_towards_the_previous_direction():
    logits = logits_with_peaks({5: 4.0, 17: 4.1})  # 17 wins unbiased
    bias = StubbornnessBias(3.0)
    assert bias(logits, torch.tensor([[16]])).argmax().item() == 17
    assert bias(logits, torch.tensor([[6]])).argmax().item() == 5


def test_bias_is_circular_at_the_wrap():
    logits = logits_with_peaks({1: 4.0, 12: 4.5})
    assert StubbornnessBias(3.0)(logits, torch.tensor([[23]])).argmax().item() == 1
    # The reweighting is the Gaussian of the circular distance: 23 and 1 are both 1 from 0.
    biased = StubbornnessBias(2.0)(torch.zeros(1, 24), torch.tensor([[0]]))[0]
    torch.testing.assert_close(biased[23], biased[1])
    torch.testing.assert_close(biased[1] / biased[0], torch.tensor(math.exp(-1 / 4)))


def test_tiny_variance_does_not_underflow():
    logits = logits_with_peaks({12: 50.0})
    out = StubbornnessBias(1e-3)(logits, torch.tensor([[0]]))
    assert torch.isfinite(out).all() and out.argmax().item() == 0


def heading_of(sector: int, turns: int = 0) -> torch.Tensor:
    return torch.tensor([[geometry.sector_to_yaw(sector) + 2 * math.pi * turns]])


@pytest.mark.parametrize(
    ("heading_sector", "target", "expected"),
    [
        (0, 0, Action.FORWARD),
        (5, 6, Action.TURN_LEFT),
        (5, 4, Action.TURN_RIGHT),
        (0, 12, Action.TURN_LEFT),  # half turn: ties turn left
        (0, 13, Action.TURN_RIGHT),
        (23, 0, Action.TURN_LEFT),  # wrap-around
        (0, 23, Action.TURN_RIGHT),
        (22, 3, Action.TURN_LEFT),
    ],
)
@pytest.mark.parametrize("turns", [-1, 0, 2])
def test_facing_controller(heading_sector, target, expected, turns):
    phi = logits_with_peaks({target: 1.0})
    action = FacingController()(phi, heading_of(heading_sector, turns))
    assert action.shape == (1,) and action.dtype == torch.int64
    assert action.item() == expected


def test_low_level_registry():
    cfg = ControllerConfig.preset("cpu")
    assert isinstance(build_low_level(cfg), FacingController)
    clear = build_low_level(ControllerConfig.preset("cpu", low_level="clearance", clearance=0.4))
    assert isinstance(clear, ClearanceController)
    assert clear.reach == pytest.approx(0.4 + cfg.body_radius)
    with pytest.raises(ValueError, match="low_level='pid': expected one of"):
        ControllerConfig.preset("cpu", low_level="pid")
    mem = build_low_level(
        ControllerConfig.preset("cpu", low_level="clearance_memory", bump_memory=3)
    )
    assert isinstance(mem, ClearanceMemoryController) and mem.memory == 3
    with pytest.raises(ValueError, match="bump_memory=0: must be an integer >= 1"):
        ControllerConfig.preset("cpu", bump_memory=0)


def room_depth(wall_x: float | None, height: int = 32, width: int = 96) -> torch.Tensor:
    """Depth [1, H, W, 1] of the sim's default rig (1.25 m, 90 degrees) over a flat floor, with a
    wall across world +x at ``wall_x`` metres (None: no wall), far (15 m) where nothing is hit."""
    vfov = math.pi / 2
    elevation = vfov / 2 - (np.arange(height) + 0.5) * vfov / height
    yaw = -np.arange(width) * 2 * math.pi / width  # column 0 faces +x, clockwise
    e, y = np.meshgrid(elevation, yaw, indexing="ij")
    with np.errstate(divide="ignore"):
        floor = np.where(e < 0, 1.25 / -np.sin(e), np.inf)
        along_x = np.cos(e) * np.cos(y)
        wall = np.where(along_x > 0, (wall_x or np.inf) / along_x, np.inf)
    depth = np.minimum(np.minimum(floor, wall), 15.0).astype(np.float32)
    return torch.from_numpy(depth)[None, ..., None]


def test_clearance_sees_a_wall_ahead_and_never_the_floor():
    c_low = ClearanceController()
    assert not c_low.blocked(room_depth(None)).any()  # floor alone: every way is free
    blocked = c_low.blocked(room_depth(0.35))[0]
    assert blocked.nonzero().flatten().tolist() == [0, 1, 2, 3, 4, 20, 21, 22, 23]  # the swept
    # body of a 0.3 m step meets the wall up to 60 degrees off; along it (0.35 m > the body
    # radius) and away is free
    assert not c_low.blocked(room_depth(0.6))[0].any()  # beyond clearance + body radius


@pytest.mark.parametrize(
    ("peaks", "wall_x", "expected"),
    [
        ({0: 3.0, 6: 1.0}, None, Action.FORWARD),  # nothing in the way: the paper's rule
        # The wall blocks sectors 20-4: the nearest free ones are 5 and 19.
        ({0: 3.0, 5: 1.0}, 0.35, Action.TURN_LEFT),  # of the two, the larger phi'
        ({0: 3.0, 19: 1.0}, 0.35, Action.TURN_RIGHT),
        ({0: 3.0, 10: 2.0, 19: 0.5}, 0.35, Action.TURN_RIGHT),  # nearest, not the most likely
        ({6: 3.0, 0: 2.0}, 0.35, Action.TURN_LEFT),  # argmax free: unchanged
    ],
)
def test_clearance_controller_turns_to_the_best_free_sector(peaks, wall_x, expected):
    phi = torch.softmax(logits_with_peaks(peaks), -1)
    action = ClearanceController()(phi, heading_of(0), room_depth(wall_x))
    assert action.shape == (1,) and action.item() == expected
    if wall_x is None:
        assert action.item() == FacingController()(phi, heading_of(0)).item()


def test_clearance_controller_walks_on_where_every_sector_is_blocked():
    phi = torch.softmax(logits_with_peaks({0: 3.0}), -1)
    closet = torch.full((1, 32, 96, 1), 0.2)
    assert ClearanceController().blocked(closet).all()
    assert ClearanceController()(phi, heading_of(0), closet).item() == Action.FORWARD


def test_clearance_controller_rejects_bad_geometry_and_shapes():
    with pytest.raises(ValueError, match="must be in .0, 0.080. m, where a 150 degree panorama"):
        ClearanceController(vertical_fov_deg=150.0, camera_height=0.3)
    with pytest.raises(ValueError, match="ControllerConfig.clearance=0"):
        ControllerConfig.preset("cpu", clearance=0)
    with pytest.raises(ValueError, match="expected depth"):
        ClearanceController().blocked(torch.zeros(32, 96))
    with pytest.raises(ValueError, match="does not match phi_biased"):
        phi = torch.softmax(torch.zeros(2, 24), -1)
        ClearanceController()(phi, torch.zeros(2, 1), room_depth(None))


# --- loss and rotation augmentation ------------------------------------------------------------


def test_rotate_panoramas_matches_np_roll_per_sample():
    pano = random_panos(np.random.default_rng(3), 3, 4, 48, 2)
    shift = torch.tensor([0, 5, 23])
    out = rotate_panoramas(pano, shift)
    for n, k in enumerate(shift.tolist()):
        np.testing.assert_array_equal(out[n].numpy(), np.roll(pano[n].numpy(), k * 2, axis=1))


def bright_column_panos(phi: torch.Tensor, height: int = 4, width: int = 48) -> torch.Tensor:
    """Dark panoramas with one bright column at the centre of sector phi[n] (yaw phi * 15 deg)."""
    pano = torch.zeros(len(phi), height, width, 4)
    cols = (-phi * (width // 24)) % width  # column c looks at yaw -c * 360 / W
    pano[torch.arange(len(phi)), :, cols] = 1.0
    return pano


def bright_sector(pano: torch.Tensor) -> torch.Tensor:
    col = pano[:, 0, :, 0].argmax(-1)
    return torch.from_numpy(geometry.yaw_to_sector(geometry.column_yaw(pano.shape[2])[col]))


def test_rotation_moves_the_waypoint_sector_with_phi():
    phi = torch.tensor([0, 3, 11, 23, 17])
    pano = bright_column_panos(phi)
    assert torch.equal(bright_sector(pano), phi)
    shift = torch.tensor([1, 5, 12, 23, 17])
    o_prev, o_curr, o_k, phi_rot = rotate_sample(pano, pano.clone(), pano.clone(), phi, shift)
    assert torch.equal(phi_rot, (phi - shift) % 24)
    for o in (o_prev, o_curr, o_k):
        assert torch.equal(bright_sector(o), phi_rot)


class BrightSectorReader(torch.nn.Module):
    """An exactly equivariant C_high double: aims at the bright column of o_k; rho = 2."""

    def forward(self, o_prev, o_curr, o_k):
        logits = torch.nn.functional.one_hot(bright_sector(o_k), 24).float() * 4
        return logits, torch.full((len(o_k), 1), 2.0)


class AlwaysNorth(torch.nn.Module):
    """A C_high double that ignores its inputs: sector 0 whatever they show."""

    def forward(self, o_prev, o_curr, o_k):
        return torch.nn.functional.one_hot(torch.zeros(len(o_k), dtype=torch.long), 24) * 4.0, (
            torch.ones(len(o_k), 1)
        )


@pytest.mark.parametrize("rotations", [1, 3, 8, 24])
def test_rotation_ensemble_keeps_an_equivariant_answer(rotations):
    phi = torch.tensor([0, 3, 11, 23, 17])
    pano = bright_column_panos(phi)
    log_probs, rho = RotationEnsemble(BrightSectorReader(), rotations)(pano, pano, pano)
    assert torch.equal(log_probs.argmax(-1), phi)
    assert torch.allclose(log_probs.exp().sum(-1), torch.ones(5))
    assert torch.allclose(rho, torch.full((5, 1), 2.0))


class AlwaysSector3(torch.nn.Module):
    """A C_high double that ignores its inputs: sector 3 whatever they show."""

    def forward(self, o_prev, o_curr, o_k):
        return torch.nn.functional.one_hot(torch.full((len(o_k),), 3), 24) * 4.0, (
            torch.ones(len(o_k), 1)
        )


def test_mirroring_moves_the_waypoint_sector_to_minus_phi():
    phi = torch.tensor([0, 3, 11, 12, 23])
    pano = bright_column_panos(phi)
    assert torch.equal(bright_sector(mirror_panoramas(pano)), (-phi) % 24)
    assert torch.equal(mirror_panoramas(mirror_panoramas(pano)), pano)
    flip = torch.tensor([True, False, True, False, True])
    o_prev, o_curr, o_k, phi_m = mirror_sample(pano, pano.clone(), pano.clone(), phi, flip)
    assert torch.equal(phi_m, torch.where(flip, (-phi) % 24, phi))
    for o in (o_prev, o_curr, o_k):
        assert torch.equal(bright_sector(o), phi_m)


@pytest.mark.parametrize("rotations", [1, 8])
def test_mirror_ensemble_keeps_an_equivariant_answer_and_reads_mirrors_back(rotations):
    phi = torch.tensor([0, 3, 11, 23, 17])
    pano = bright_column_panos(phi)
    ensemble = RotationEnsemble(BrightSectorReader(), rotations, mirror=True)
    log_probs, rho = ensemble(pano, pano, pano)
    assert torch.equal(log_probs.argmax(-1), phi)
    assert torch.allclose(rho, torch.full((5, 1), 2.0))
    # A mirror-blind answer of sector 3 reads as 3 unmirrored and as -3 = 21 mirrored.
    log_probs, _ = RotationEnsemble(AlwaysSector3(), 1, mirror=True)(pano, pano, pano)
    assert torch.allclose(log_probs[:, 3], log_probs[:, 21])
    assert (log_probs[:, 3] > log_probs[:, 4]).all()


@pytest.mark.parametrize("mirror", [False, True])
def test_loss_mirror_augmentation_mirrors_half_the_samples_with_their_labels(mirror):
    cfg = ControllerConfig.preset("cpu", augment_rotation=False, augment_mirror=mirror, **TINY)
    seen = []

    class Recorder(BrightSectorReader):
        def forward(self, o_prev, o_curr, o_k):
            seen.append(bright_sector(o_k))
            return super().forward(o_prev, o_curr, o_k)

    phi = torch.full((64,), 3)
    pano = bright_column_panos(phi)
    out = ControllerLoss(Recorder(), cfg).train()(pano, pano, pano, phi, torch.ones(64))
    assert out["phi_accuracy"].item() == 1.0  # every label moved with its panoramas
    mirrored = int((seen[0] == 21).sum())
    assert int((seen[0] == 3).sum()) + mirrored == 64
    assert 16 < mirrored < 48 if mirror else mirrored == 0


def test_rotation_ensemble_spreads_an_orientation_blind_answer():
    pano = bright_column_panos(torch.tensor([4, 9]))
    log_probs, _ = RotationEnsemble(AlwaysNorth(), 24)(pano, pano, pano)
    assert torch.allclose(log_probs, log_probs[:, :1].expand(2, 24))
    with pytest.raises(ValueError, match="must divide 24"):
        RotationEnsemble(AlwaysNorth(), 7)


def test_loss_terms_metrics_and_shape_checks():
    cfg = ControllerConfig.preset("cpu", **TINY)
    loss_fn = ControllerLoss(seeded(0, HighLevelController, cfg), cfg).eval()
    o = random_panos(np.random.default_rng(4), 6, 16, 48, 4)
    phi, rho = torch.arange(6), torch.linspace(0.0, 2.0, 6)
    out = loss_fn(o, o, o, phi, rho)
    torch.testing.assert_close(out["loss"], out["loss_phi"] + out["loss_rho"])
    assert 0.0 <= out["phi_accuracy"].item() <= 1.0 and out["rho_abs_error"].item() >= 0.0
    with pytest.raises(ValueError, match=r"phi \[N\], rho \[N\]"):
        loss_fn(o, o, o, phi, rho[:, None])


def test_loss_decreases_on_a_tiny_synthetic_problem():
    cfg = ControllerConfig.preset(
        "cpu", conv_channels=(8, 8, 8, 8), classifier_hidden=(32,), regressor_hidden=(32,), **TINY
    )
    loss_fn = ControllerLoss(seeded(0, HighLevelController, cfg), cfg)
    phi = torch.arange(24)
    o_k = bright_column_panos(phi, height=16)
    o_prev = o_curr = torch.zeros_like(o_k)
    rho = torch.full((24,), 1.5)  # rotation leaves rho unchanged, so it must not depend on phi
    opt = torch.optim.Adam(loss_fn.parameters(), lr=1e-2)

    def eval_loss() -> float:
        loss_fn.eval()
        with torch.no_grad():
            value = loss_fn(o_prev, o_curr, o_k, phi, rho)["loss"].item()
        loss_fn.train()
        return value

    before = eval_loss()
    for _ in range(25):
        opt.zero_grad()
        loss_fn(o_prev, o_curr, o_k, phi, rho)["loss"].backward()
        opt.step()
    assert eval_loss() < 0.6 * before


def test_clearance_memory_walks_round_what_it_bumped_into_then_heads_back():
    c_low = ClearanceMemoryController(memory=5)
    phi = torch.softmax(logits_with_peaks({0: 3.0, 1: 1.0}), -1)
    floor = room_depth(None)  # the depth shows nothing in the way (a low table hides below it)
    bumps = torch.zeros(1, 24, dtype=torch.int64)
    no_bump, bump = torch.tensor([[False]]), torch.tensor([[True]])
    # No collision remembered: the clearance rule, and nothing to remember.
    action, out, walked = c_low(phi, heading_of(0), floor, no_bump, bumps, torch.tensor([[0]]))
    assert action.item() == ClearanceController()(phi, heading_of(0), floor).item()
    assert action.item() == Action.FORWARD and not out.any() and walked.item() == 1
    # That FORWARD collided: sector 0 is blocked, the agent turns to the free neighbour with the
    # larger phi' (turning does not count the memory down).
    action, bumps, walked = c_low(phi, heading_of(0), floor, bump, bumps, walked)
    assert action.item() == Action.TURN_LEFT and walked.item() == 0
    assert bumps[0].nonzero().flatten().tolist() == [0] and bumps[0, 0].item() == 5
    actions = []
    for _ in range(6):
        action, bumps, walked = c_low(phi, heading_of(1), floor, no_bump, bumps, walked)
        actions.append(action.item())
    # Five FORWARD steps along sector 1, then sector 0 is free again and it turns back.
    assert actions == [Action.FORWARD] * 5 + [Action.TURN_RIGHT] and not bumps.any()
    with pytest.raises(ValueError, match=r"expected bumps \(1, 24\)"):
        c_low(phi, heading_of(0), floor, no_bump, bumps[:, :12], walked)


def moves_past_a_low_obstacle(c_low: ClearanceMemoryController, steps: int = 80) -> int:
    """FORWARDs that moved in ``steps`` steps where C_high points at sector 0 and something the
    depth does not show blocks sectors 22-3, one more than the memory's 5; heading sector 0."""
    phi = torch.softmax(logits_with_peaks({0: 3.0}), -1)
    floor = room_depth(None)
    obstacle = {22, 23, 0, 1, 2, 3}
    bumps = torch.zeros(1, 24, dtype=torch.int64)
    heading, walked, collision, moved = 0, torch.tensor([[0]]), False, 0
    turn = {Action.TURN_LEFT: 1, Action.TURN_RIGHT: -1}
    for _ in range(steps):
        action, bumps, walked = c_low(
            phi, heading_of(heading), floor, torch.tensor([[collision]]), bumps, walked
        )
        collision = action.item() == Action.FORWARD and heading in obstacle
        moved += action.item() == Action.FORWARD and not collision
        heading = (heading + turn.get(action.item(), 0)) % 24
    return moved


def test_a_memory_of_moved_steps_walks_clear_of_an_obstacle_wider_than_it():
    # Counting every FORWARD, the sectors bumped first free up while the agent bumps into the
    # last ones: it stays pressed against the obstacle, never moving.
    assert moves_past_a_low_obstacle(ClearanceMemoryController(memory=5)) == 0
    # Counting the FORWARDs that moved, all six stay blocked until it has walked five steps
    # along sector 21, the nearest free one (twice in 80 steps: this obstacle never ends).
    assert moves_past_a_low_obstacle(ClearanceMovedMemoryController(memory=5)) == 10
    assert (
        build_low_level(
            ControllerConfig.preset("cpu", low_level="clearance_memory_moved", bump_memory=3)
        ).memory
        == 3
    )


def test_a_memory_of_moved_steps_forgets_its_bumps_where_nothing_is_left_free():
    c_low = ClearanceMovedMemoryController(memory=5)
    phi = torch.softmax(logits_with_peaks({0: 3.0}), -1)
    bumps = torch.full((1, 24), 5, dtype=torch.int64)
    bumps[0, 0] = 0  # only sector 0 is free of bumps, and it collided now
    action, bumps, walked = c_low(
        phi, heading_of(0), room_depth(None), torch.tensor([[True]]), bumps, torch.tensor([[1]])
    )
    # Nothing counts down a collided FORWARD: with every sector blocked the bumps are forgotten.
    assert not bumps.any() and action.item() == Action.FORWARD and walked.item() == 1
