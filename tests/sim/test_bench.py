"""`pointcog bench --json` gives the keys DESIGN.md promises (figures, not timing assertions)."""

from __future__ import annotations

import json
import subprocess
import sys


def test_bench_pipeline_json_keys(scenes_dir):
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "bench", "--only", "pipeline", "--json"], capture_output=True, text=True, check=True
    )
    data = json.loads(out.stdout)
    stages = data["pipeline"]["stage_ms"]
    assert {"detect", "gesture", "segment", "direction", "objects", "target", "descriptor"} <= set(stages)
    assert all(v > 0 for v in stages.values())
    assert data["pipeline"]["total_ms"] >= data["pipeline"]["geometry_ms"] > 0
    assert data["machine"]["cores_used"] >= 1


def test_bench_render_json_keys():
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "bench", "--only", "render", "--frames", "3", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    r = json.loads(out.stdout)["render"]
    for key in (
        "frame_ms",
        "bare_ms",
        "pass_ms",
        "triangles",
        "build_ms",
        "ratio",
        "fps",
        "frame_cpu_ms",
        "bare_cpu_ms",
        "ratio_cpu",
        "fps_cpu",
    ):
        assert r[key] > 0, key
    assert abs(r["ratio_cpu"] - r["frame_cpu_ms"] / r["bare_cpu_ms"]) < 1e-3


def test_bench_env_json_keys():
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "bench", "--only", "env", "--env-resets", "25", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    e = json.loads(out.stdout)["env"]
    assert e["steps_per_s_320"] > 0 and e["steps_per_s_640"] > 0
    assert e["memory"]["resets"] == 25 and e["memory"]["reset_ms_median"] > 0
    assert "reset_rss_growth_mb" in e


def test_dataset_bench_reports_the_efficiency(monkeypatch, tmp_path):
    """``efficiency`` is the 2-worker frame rate over twice the one-core Kinect frame rate (children faked)."""
    import sim.bench as bench

    fps = {1: [4.0, 5.0, 6.0], 2: [7.0, 8.0, 9.0]}
    calls: list[str] = []
    one_core = iter([16.0, 24.0])  # the machine sped up during the bench: the ratio uses the mean of the two

    def runs(spec, workers, repeats):
        calls.append(f"{spec.get('views', 1)}x{workers}")
        return {"fps": fps[workers], "sizes": [500e3] * repeats}

    def frame_fps(scene_path, frames=40):
        calls.append("one-core")
        return next(one_core)

    monkeypatch.setattr(bench, "_dataset_runs_in_child", runs)
    monkeypatch.setattr(bench, "_one_core_frame_fps", frame_fps)
    d = bench.dataset_bench(scenes=4, repeats=3, scene_path=tmp_path / "unused.yaml")
    assert calls == ["one-core", "1x1", "1x2", "one-core", "4x1", "4x2"]  # the two bracket the runs the ratio uses
    assert all(d[f"cpu_steal_workers_{w}"] is None or 0.0 <= d[f"cpu_steal_workers_{w}"] <= 1.0 for w in (1, 2))
    assert d["fps_workers_1"] == 5.0 and d["fps_workers_2"] == 8.0
    assert d["one_core_frame_fps"] == 20.0 and d["one_core_frame_fps_runs"] == [16.0, 24.0] and d["efficiency"] == 0.2
    assert d["views4"]["efficiency"] == 0.2  # the fake's 4-view runs have the same rates
    assert d["one_worker_share"] == 0.25 and d["scaling"] == 1.6  # 0.25 x 1.6 / 2 = the efficiency


def test_bench_prints_the_dataset_efficiency_and_its_two_factors(monkeypatch, tmp_path, capsys):
    import sim.bench as bench
    from sim import cli

    fps = {1: [4.0, 5.0, 6.0], 2: [7.0, 8.0, 9.0]}
    monkeypatch.setattr(bench, "_dataset_runs_in_child", lambda spec, workers, repeats: {"fps": fps[workers], "sizes": [500e3] * repeats})
    monkeypatch.setattr(bench, "_one_core_frame_fps", lambda scene_path, frames=40: 20.0)
    assert cli.main(["bench", "--only", "dataset", "--dataset-scenes", "4"]) == 0
    out = capsys.readouterr().out
    assert "dataset efficiency 0.200" in out and "share 0.250 x scaling 1.6 / 2" in out and "mean of 20.0 and 20.0" in out


def test_steal_share_from_two_proc_stat_readings():
    from sim.bench import _cpu_times, _steal_share

    assert _steal_share((1000, 100), (2000, 350)) == 0.25
    assert _steal_share(None, (2000, 350)) is None and _steal_share((2000, 350), (2000, 350)) is None
    now = _cpu_times()
    assert now is None or (now[0] >= now[1] >= 0)
