"""Rotation (and mirror) ensemble of C_high at inference: average over symmetries of its inputs.

C_high's panoramas have a fixed global orientation, so rotating all three by ``k`` sectors must
move the answer from sector ``phi`` to ``phi - k`` (the training augmentation teaches exactly
that). A flattening encoder is only approximately equivariant; averaging the log-probabilities of
``R`` evenly spaced rotations, each rolled back, makes the direction estimate equivariant to those
rotations and less noisy (rho, which does not depend on the orientation, is averaged). With
``mirror``, each rotation is also read mirrored (the mirror-image house, where the answer is
``-phi``; `loss.mirror_panoramas`), which a C_high trained without mirror augmentation has never
seen; its lights' arrangement is mirrored too. Not in the paper; costs ``R`` (``2R``) C_high
passes per step, one after another (one batched pass of R x N inputs changes the outputs' last
bits and, on the CPU, was no faster beyond N = 1). What it gains is measured by
``controller_eval``'s ``sector_samples`` (the README: "Averaging C_high over rotations").

Example:
    >>> ensemble = RotationEnsemble(c_high, rotations=8, mirror=True)
    >>> log_probs, rho = ensemble(o_prev, o_curr, o_k)
"""

from __future__ import annotations

import torch
from torch import nn

from topovln.modules.controller.loss import mirror_panoramas, rotate_panoramas
from topovln.world.geometry import N_SECTORS


class RotationEnsemble(nn.Module):
    """``forward(o_prev, o_curr, o_k) -> (log_probs [N, 24], rho [N, 1])`` averaged over
    ``rotations`` (a divisor of 24) evenly spaced rotations of ``c_high``'s inputs, and with
    ``mirror`` over their mirror images too."""

    def __init__(self, c_high: nn.Module, rotations: int, mirror: bool = False):
        super().__init__()
        if rotations < 1 or N_SECTORS % rotations:
            raise ValueError(
                f"RotationEnsemble: rotations={rotations!r} must divide {N_SECTORS} (1 = off)"
            )
        self.c_high = c_high
        self.shifts = tuple(i * N_SECTORS // rotations for i in range(rotations))
        self.mirrors = (False, True) if mirror else (False,)

    def forward(
        self, o_prev: torch.Tensor, o_curr: torch.Tensor, o_k: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        n = o_curr.shape[0]
        sectors = torch.arange(N_SECTORS, device=o_curr.device)
        log_probs = rho = None
        for mirrored in self.mirrors:
            for k in self.shifts:
                shift = torch.full((n,), k, dtype=torch.int64)
                inputs = [rotate_panoramas(o, shift) for o in (o_prev, o_curr, o_k)]
                if mirrored:
                    inputs = [mirror_panoramas(o) for o in inputs]
                logits, r = self.c_high(*inputs)
                lp = logits.log_softmax(-1)
                # Sector s of the rotated input is sector s + k of the original one; of the
                # mirrored rotated input, sector k - s.
                lp = lp[:, (k - sectors) % N_SECTORS] if mirrored else torch.roll(lp, k, dims=-1)
                log_probs = lp if log_probs is None else log_probs + lp
                rho = r if rho is None else rho + r
        passes = len(self.shifts) * len(self.mirrors)
        return log_probs / passes, rho / passes


def ensembled(c_high: nn.Module, rotations: int, mirror: bool = False) -> nn.Module:
    """``c_high`` as a `RotationEnsemble` of ``rotations`` (and ``mirror``); itself for 1 rotation
    without mirror, the paper's."""
    return RotationEnsemble(c_high, rotations, mirror) if rotations > 1 or mirror else c_high
