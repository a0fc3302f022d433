"""Sweeps on a local Ray: the same numbers as the same runs done one after the other, failed
runs reported without losing the others, the table written and rendered."""

import math

import pytest

import rac


@pytest.fixture(scope="module")
def ray_local():
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    yield ray
    ray.shutdown()


def twenty_specs():
    design = rac.monte_carlo_design(duration=2.0)
    specs = rac.monte_carlo(10, seed=5, controllers=("ra_physical", "pd_gravity"), design=design)
    assert len(specs) == 20
    return specs


def test_a_sweep_on_ray_gives_exactly_the_sequential_numbers(ray_local):
    specs = twenty_specs()
    on_ray = rac.sweep(specs, progress=False)
    here = rac.run_sequential(specs)
    assert on_ray == here  # every float bit for bit, in spec order
    assert all(r["status"] == "ok" for r in on_ray)
    # The draws differ: payloads, noise and results are not all the same.
    assert len({r["payload"] for r in on_ray}) > 5
    assert len({r["rms_mm"] for r in on_ray}) == 20


def test_a_failed_run_is_a_row_and_the_others_survive(ray_local, tmp_path):
    specs = twenty_specs()[:4]
    bad = dict(specs[0], period=-1.0)
    rows = rac.sweep(specs[:2] + [bad] + specs[2:], progress=False)
    assert [r["status"] == "ok" for r in rows] == [True, True, False, True, True]
    assert rows[2]["status"].startswith("error") and "period" in rows[2]["status"]
    assert rows[2]["rms_mm"] is None
    table = rac.robustness_table(rows)
    assert "| RA (physical est.) |" in table and "| PD + g |" in table
    ra_row = next(line for line in table.splitlines() if line.startswith("| RA (physical est.)"))
    assert ra_row.endswith("| 1 |"), ra_row  # the failed one is counted apart
    out = rac.write_table(rows, str(tmp_path / "sweep.parquet"))
    import pyarrow.parquet as pq

    back = pq.read_table(out).to_pylist()
    assert len(back) == 5
    assert back[0]["rms_mm"] == rows[0]["rms_mm"]
    assert back[2]["rms_mm"] is None or math.isnan(back[2]["rms_mm"])


def test_a_diverging_run_is_a_row_that_says_so_and_the_others_survive(ray_local):
    specs = twenty_specs()[:2]
    # Table 1's gains at 7.1 ms without actuator limits: the wrist loops are unstable.
    unstable = dict(rac.paper_cycle("ra_paper", 7.1e-3, 1), preset="table1", torque_limits=False, duration=3.0)
    rows = rac.sweep([specs[0], unstable, specs[1]], progress=False)
    assert rows[1]["status"].startswith("diverged at"), rows[1]["status"]
    assert rows[1]["diverged_s"] is not None and rows[1]["diverged_s"] < 3.0
    assert [r["status"] for r in (rows[0], rows[2])] == ["ok", "ok"]
    here = rac.run_sequential(specs)
    assert [rows[0]["rms_mm"], rows[2]["rms_mm"]] == [r["rms_mm"] for r in here]
    table = rac.robustness_table(rows)
    ra_row = next(line for line in table.splitlines() if line.startswith("| RA (paper est.)"))
    assert "| 0 of 1 |" in ra_row, ra_row  # diverged: not bounded


def test_a_design_with_an_unknown_field_or_controller_is_refused():
    with pytest.raises(ValueError, match="unknown design field"):
        rac.monte_carlo_design(mass=0.1)
    with pytest.raises(ValueError, match="unknown controller"):
        rac.monte_carlo(2, controllers=("pid",))


def test_the_gain_search_finds_the_grid_minimum_the_sequential_runs_find(ray_local, tmp_path):
    grid = dict(loop_scales=(0.5, 1.0), convergence_ratios=(0.25, 0.5))
    rows = rac.tune(
        controllers=("pd_gravity", "ra_physical"),
        period=7.1e-3,
        seeds=(1,),
        duration=2.0,
        storage_path=str(tmp_path),
        **grid,
    )
    assert [r["controller"] for r in rows] == ["pd_gravity", "ra_physical"]
    for r in rows:
        assert r["trials"] == 4 and r["feasible"]
        assert r["loop_scale"] <= 1.0
        # The same grid, run here one by one: the same minimum, bit for bit.
        best = None
        for s in grid["loop_scales"]:
            for c in grid["convergence_ratios"]:
                spec = rac.paper_cycle(r["controller"], 7.1e-3, 1)
                spec["duration"] = 2.0
                spec["tuning"] = {"loop_scale": s, "convergence_ratio": c}
                rms = rac.run(spec)["summary"]["rms_mm"]
                best = rms if best is None else min(best, rms)
        assert r["rms_mm"] == best
    table = rac.tune_table(rows)
    assert "| PD + g |" in table and "| RA (physical est.) |" in table
    # A tuning above the budget is refused.
    spec = rac.paper_cycle("pd_gravity", 7.1e-3, 1)
    spec["tuning"] = {"loop_scale": 1.5, "convergence_ratio": 0.5}
    with pytest.raises(ValueError, match="loop_scale"):
        rac.run(spec)


def test_a_dying_worker_is_reported_and_loses_no_other_result(ray_local):
    # Nested, so that Ray pickles it by value (a worker cannot import the test module).
    def dies_on_seed_77(spec_text):
        """Kills its own process for the spec with seed 77 (as a segfault or the OOM killer
        would) and runs every other spec normally."""
        import json
        import os

        from rac._rac import run_json

        if json.loads(spec_text)["seed"] == 77:
            os._exit(1)
        return run_json(spec_text)[0]

    specs = twenty_specs()[:4]
    doomed = dict(specs[1], seed=77)
    swept = specs[:2] + [doomed] + specs[2:]
    rows = rac.sweep(swept, progress=False, max_retries=1, task=dies_on_seed_77)
    assert len(rows) == 5
    assert rows[2]["status"].startswith("worker died"), rows[2]["status"]
    assert rows[2]["rms_mm"] is None
    # The other four are exactly what they are without the fault.
    others = [r for i, r in enumerate(rows) if i != 2]
    here = rac.run_sequential(specs)
    for a, b in zip(others, here):
        assert {k: v for k, v in a.items() if k != "index"} == {k: v for k, v in b.items() if k != "index"}
