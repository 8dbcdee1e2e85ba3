"""Training loss of C_high: 0.5 CE(phi) + 0.5 MSE(rho), with whole-sector rotation augmentation.

Rotating all three panoramas of a sample by ``k`` sectors (rolling the width by ``k * W // 24``
columns) moves what was in sector ``s`` to sector ``s - k`` (docs/architecture.md), so the target
direction becomes ``phi - k``; the distance rho does not change (the appendix says "rotating all
observation panoramas and rho", but only the direction phi depends on the orientation).

Mirroring all three (column ``c`` <- column ``-c``; an addition to the paper, `augment_mirror`)
gives the panoramas of the mirror-image house (world yaw -> -yaw, the lights' arrangement
mirrored too), whose direction is ``-phi``; rho does not change.

Example:
    >>> loss_fn = ControllerLoss(HighLevelController(cfg), cfg)
    >>> out = loss_fn(o_prev, o_curr, o_k, phi, rho)  # panoramas [B, H, W, 4], phi [B], rho [B]
    >>> out["loss"].backward()
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import nn

from topovln.modules.controller.config import ControllerConfig
from topovln.modules.controller.heads import HighLevelController
from topovln.world.geometry import N_SECTORS, columns_per_sector


def rotate_panoramas(pano: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
    """Roll each panorama [N, H, W, C] by ``shift[n] * W // 24`` columns (like np.roll)."""
    n, h, w, c = pano.shape
    if shift.shape != (n,):
        raise ValueError(f"rotate_panoramas: shift must be [{n}], got {tuple(shift.shape)}")
    cols = torch.arange(w, device=pano.device)
    # np.roll by r puts column c - r at column c.
    src = (cols[None, :] - shift[:, None].to(pano.device) * columns_per_sector(w)) % w
    return torch.gather(pano, 2, src[:, None, :, None].expand(n, h, w, c))


def rotate_sample(
    o_prev: torch.Tensor,
    o_curr: torch.Tensor,
    o_k: torch.Tensor,
    phi: torch.Tensor,
    shift: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Rotate a batch of samples by ``shift`` [N] sectors each; returns the panoramas and phi."""
    rotated = tuple(rotate_panoramas(o, shift) for o in (o_prev, o_curr, o_k))
    return (*rotated, (phi - shift.to(phi.device)) % N_SECTORS)


def mirror_panoramas(pano: torch.Tensor) -> torch.Tensor:
    """Each panorama [N, H, W, C] of the mirror-image world (yaw -> -yaw): column c of the
    result is column -c (mod W), so what was in sector s is in sector -s."""
    w = pano.shape[2]
    return pano[:, :, (-torch.arange(w, device=pano.device)) % w]


def mirror_sample(
    o_prev: torch.Tensor,
    o_curr: torch.Tensor,
    o_k: torch.Tensor,
    phi: torch.Tensor,
    flip: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Mirror the samples where ``flip`` (bool [N]) is set; returns the panoramas and phi."""
    where = flip.to(o_curr.device)[:, None, None, None]
    mirrored = tuple(torch.where(where, mirror_panoramas(o), o) for o in (o_prev, o_curr, o_k))
    return (*mirrored, torch.where(flip.to(phi.device), (-phi) % N_SECTORS, phi))


class ControllerLoss(nn.Module):
    """Weighted CE + MSE of a `HighLevelController`; rotation (and with augment_mirror, mirror)
    augmentation in training mode.

    ``forward`` returns a TensorDict with ``loss`` (the sum of ``loss_phi`` and ``loss_rho``, the
    weighted terms) and the detached metrics ``phi_accuracy`` and ``rho_abs_error`` (metres).
    """

    def __init__(self, c_high: HighLevelController, config: ControllerConfig):
        super().__init__()
        self.c_high = c_high
        self.config = config
        self.generator = torch.Generator().manual_seed(config.seed)

    def forward(
        self,
        o_prev: torch.Tensor,
        o_curr: torch.Tensor,
        o_k: torch.Tensor,
        phi: torch.Tensor,
        rho: torch.Tensor,
    ) -> TensorDict:
        n = o_curr.shape[0]
        if o_curr.ndim != 4 or phi.shape != (n,) or rho.shape != (n,):
            raise ValueError(
                f"ControllerLoss: expected panoramas [N, H, W, 4], phi [N], rho [N]; got "
                f"{tuple(o_curr.shape)}, {tuple(phi.shape)}, {tuple(rho.shape)}"
            )
        if self.training and self.config.augment_rotation:
            shift = torch.randint(N_SECTORS, (n,), generator=self.generator)
            o_prev, o_curr, o_k, phi = rotate_sample(o_prev, o_curr, o_k, phi, shift)
        if self.training and self.config.augment_mirror:  # half the samples, drawn after shift
            flip = torch.rand(n, generator=self.generator) < 0.5
            o_prev, o_curr, o_k, phi = mirror_sample(o_prev, o_curr, o_k, phi, flip)
        phi_logits, rho_pred = self.c_high(o_prev, o_curr, o_k)
        rho_pred = rho_pred.squeeze(-1)
        loss_phi = self.config.phi_loss_weight * F.cross_entropy(phi_logits, phi)
        loss_rho = self.config.rho_loss_weight * F.mse_loss(rho_pred, rho.float())
        with torch.no_grad():
            accuracy = (phi_logits.argmax(-1) == phi).float().mean()
            abs_error = (rho_pred - rho).abs().mean()
        return TensorDict(
            loss=loss_phi + loss_rho,
            loss_phi=loss_phi,
            loss_rho=loss_rho,
            phi_accuracy=accuracy,
            rho_abs_error=abs_error,
        )
