"""``job: vln_eval``: the integrated agents (planner + controller, or end-to-end policies) from
instruction to STOP, the paper's Table 3 (see ``topovln.evaluate.vln``)."""

from __future__ import annotations

from typing import Any

from topovln.evaluate.vln import VLNEvalConfig, evaluate_vln
from topovln.recipes import Recipe, register_job
from topovln.tracking import Run
from topovln.train.dataset import open_dataset


@register_job("vln_eval", config=VLNEvalConfig)
def run_vln_eval(recipe: Recipe[VLNEvalConfig], run: Run) -> dict[str, Any]:
    cfg = recipe.config
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    result = evaluate_vln(
        cfg,
        source,
        run.dir,
        recipe.seed,
        log_image=lambda name, img: run.log_image(name, img, step=0),
        log_video=lambda name, frames: run.log_video(name, frames, step=0),
    )
    print((run.dir / "table.md").read_text())
    summary: dict[str, Any] = {"rows": len(result.rows)}
    for r in result.rows:
        for name in ("sr", "spl", "ps", "cs", "os", "ne", "ndtw"):
            if r[name] is not None:  # PS / CS of an agent without a plan
                summary[f"{r['agent']}/{r['map']}/{r['split']}/{name}"] = r[name]
    return summary
