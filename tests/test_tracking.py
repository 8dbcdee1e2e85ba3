"""Run directories, CSV scalars, images, videos, summaries, and wandb's offline fallback."""

import json

import cv2
import numpy as np
import pytest

from topovln import tracking
from topovln.recipes import TrackingConfig
from topovln.tracking import Run, progress, wandb_mode

CSV = TrackingConfig(backends=["csv"])


def test_run_directory_csv_scalars_media_and_summary(tmp_path, monkeypatch):
    monkeypatch.setattr(tracking.time, "strftime", lambda fmt: "20260101-120000")
    with Run.create("demo", tmp_path / "runs", CSV) as run:
        assert run.dir == tmp_path / "runs" / "demo-20260101-120000"
        run.log_scalars({"train/loss": 0.5, "train/acc": np.float32(0.25)}, step=1)
        run.log_scalars({"train/loss": 0.25}, step=2)
        image = np.zeros((8, 12, 3), np.uint8)
        image[..., 0] = 255  # red, to check the RGB -> BGR conversion
        png = run.log_image("viz/map", image, step=3)
        frames = np.full((5, 16, 32, 3), 128, np.uint8)
        video = run.log_video("viz/walk", frames, step=3)
        run.summary({"success_rate": np.float64(0.5)})
        run.summary({"spl": 0.25})
    scalars = run.dir / "csv" / "scalars"
    assert (scalars / "train" / "loss.csv").read_text() == "1,0.5\n2,0.25\n"
    assert (scalars / "train" / "acc.csv").read_text() == "1,0.25\n"
    assert png == run.dir / "images" / "viz" / "map_000003.png"
    assert cv2.imread(str(png))[0, 0].tolist() == [0, 0, 255]
    capture = cv2.VideoCapture(str(video))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 5
    capture.release()
    summary = json.loads((run.dir / "summary.json").read_text())
    assert summary == {"success_rate": 0.5, "spl": 0.25}
    with Run.create("demo", tmp_path / "runs", CSV) as second:
        assert second.dir.name == "demo-20260101-120000-1"


def test_log_image_copies_a_file_and_rejects_bad_arrays(tmp_path):
    with Run.create("img", tmp_path, TrackingConfig(backends=[])) as run:
        source = tmp_path / "source.png"
        cv2.imwrite(str(source), np.zeros((4, 4), np.uint8))
        copied = run.log_image("top", source, step=0)
        assert copied.read_bytes() == source.read_bytes()
        with pytest.raises(ValueError, match=r"uint8, got float32 \[4, 4, 3\]"):
            run.log_image("bad", np.zeros((4, 4, 3), np.float32), step=0)


def test_wandb_mode_auto_detects_credentials(tmp_path, monkeypatch):
    for var in ("WANDB_MODE", "WANDB_API_KEY", "WANDB_BASE_URL"):
        monkeypatch.delenv(var, raising=False)
    netrc_file = tmp_path / "netrc"
    monkeypatch.setenv("NETRC", str(netrc_file))
    assert wandb_mode("auto") == "offline"  # no netrc file at all
    netrc_file.write_text("machine example.com login u password p\n")
    assert wandb_mode("auto") == "offline"
    netrc_file.write_text("machine api.wandb.ai login user password secret\n")
    assert wandb_mode("auto") == "online"
    netrc_file.unlink()
    monkeypatch.setenv("WANDB_API_KEY", "k" * 40)
    assert wandb_mode("auto") == "online"
    monkeypatch.setenv("WANDB_MODE", "disabled")
    assert wandb_mode("auto") is None  # wandb reads WANDB_MODE itself
    assert wandb_mode("offline") == "offline"


def test_wandb_offline_run_lands_in_the_run_directory(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "offline")
    for var in ("WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR"):
        monkeypatch.setenv(var, str(tmp_path / var.lower()))
    tracking_config = TrackingConfig(backends=["csv", "wandb"], project="topovln-test")
    with Run.create("wb", tmp_path / "runs", tracking_config, config={"seed": 3}) as run:
        run.log_scalars({"train/loss": 1.5}, step=4)
        run.log_image("viz/map", np.zeros((4, 4, 3), np.uint8), step=4)
        run.summary({"success_rate": 0.5})
    offline = list((run.dir / "wandb").glob("offline-run-*"))
    assert len(offline) == 1 and list(offline[0].glob("run-*.wandb"))
    assert (run.dir / "csv" / "scalars" / "train" / "loss.csv").read_text() == "4,1.5\n"


def test_progress_counts_every_item():
    assert list(progress(range(5), "count")) == [0, 1, 2, 3, 4]
