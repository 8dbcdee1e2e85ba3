"""``topovln bench planner`` on the tiny dataset: the report's keys and their sense."""

from __future__ import annotations

from topovln.bench.planner import bench_planner


def test_bench_planner_reports_real_batch_throughput(tiny):
    config, data, _ = tiny
    report = bench_planner(data=str(data), maps_cache=config.maps_cache, batches=1)
    for key in (
        "cmtp_train_episodes_per_s",
        "cmtp_exact_train_episodes_per_s",
        "gnn_train_episodes_per_s",
        "matmul_gflops",
        "pad_fraction",
        "pad_fraction_unbucketed",
    ):
        assert report[key] >= 0, key
    assert report["cmtp_train_episodes_per_s"] > 0 and report["matmul_gflops"] > 0
    assert 0 <= report["pad_fraction"] < 1 and report["train_samples"] > 0
    assert report["prefixes_per_path"] == 3 and report["bucket_pool"] == 4
