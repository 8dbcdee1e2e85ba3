"""Planner jobs: ``planner_train`` (one model), ``planner_eval`` (Table 1 and the cross-modal
attention pictures) and ``features_pretrain`` (the node encoder on its own)."""

from __future__ import annotations

from dataclasses import dataclass, field

from topovln.evaluate.planner import PlannerEvalConfig, evaluate_planners
from topovln.modules.features import FeatureConfig
from topovln.recipes import Recipe, register_job
from topovln.tracking import Run
from topovln.train.dataset import open_dataset
from topovln.train.planner import PlannerTrainConfig, pretrain_node_encoder, train_planner
from topovln.viz.attention import attention_figure


@register_job("planner_train", config=PlannerTrainConfig, distributed=True)
def run_planner_train(recipe: Recipe[PlannerTrainConfig], run: Run) -> dict:
    cfg = recipe.config
    return train_planner(
        cfg, open_dataset(cfg.dataset, cfg.maps_cache), run.dir, recipe.seed, run.log_scalars
    )


@register_job("planner_eval", config=PlannerEvalConfig)
def run_planner_eval(recipe: Recipe[PlannerEvalConfig], run: Run) -> dict:
    cfg = recipe.config
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    result = evaluate_planners(cfg, source, run.dir, recipe.seed)
    for i, ex in enumerate(result.attention):
        title = (
            f"{cfg.attention_model}, episode {ex.episode_id} ({ex.scene_id}, {ex.kind} map):"
            f" plan of {len(ex.plan_xy)} nodes ends {ex.final_distance:.1f} m from the goal"
        )
        img = attention_figure(
            source.house(ex.scene_id),
            ex.plan_xy,
            ex.words,
            ex.attention,
            ex.goal,
            ex.reference,
            title,
        )
        run.log_image(f"attention/{ex.kind}_episode{ex.episode_id}", img[..., ::-1], step=i)
    return {**result.summary, "attention_pictures": len(result.attention)}


@dataclass(frozen=True)
class FeaturesPretrainConfig:
    """Pretrain the node encoder on a dataset's train houses (overwrites features.encoder_path)."""

    # Dataset folder whose train houses give the views (val_unseen houses: held out).
    dataset: str = "data/topovln-cpu"
    # Map store the dataset's maps are read from.
    maps_cache: str = "cache/maps"
    # The encoder and its pretraining settings.
    features: FeatureConfig = field(default_factory=lambda: FeatureConfig.preset("paper"))

    @classmethod
    def preset(cls, name: str) -> FeaturesPretrainConfig:
        return cls(features=FeatureConfig.preset(name))


@register_job("features_pretrain", config=FeaturesPretrainConfig)
def run_features_pretrain(recipe: Recipe[FeaturesPretrainConfig], run: Run) -> dict:
    cfg = recipe.config
    if cfg.features.backbone != "pretrained":
        raise ValueError(
            f"features_pretrain: features.backbone={cfg.features.backbone!r}; only "
            "the 'pretrained' encoder is pretrained"
        )
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    metrics = pretrain_node_encoder(source, cfg.features, recipe.seed, run.log_scalars)
    return {**metrics, "encoder_path": cfg.features.encoder_path}
