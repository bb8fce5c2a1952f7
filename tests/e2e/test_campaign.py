"""`offboard campaign`: the --vary grammar, paired reproducible draws, bit-identical results on the local pool
and on a real Dask cluster, resuming after an interrupt, and worst runs that `offboard sim` flies again."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from offboard.campaign.build import make_tasks
from offboard.campaign.campaign import run_campaign
from offboard.campaign.runner import NONDETERMINISTIC
from offboard.campaign.spec import CampaignSpec, load_campaign_file, parse_vary
from offboard.campaign.store import ResultStore
from offboard.config import ConfigError
from offboard.scenario import load_scenario
from offboard.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
REALISTIC = str(ROOT / "configs/paper_realistic.yaml")


def small_spec(**kw) -> CampaignSpec:
    """6 runs x 2 controllers, 4 s each, over most kinds of variation at once."""
    vary = ["mass_kg=-40%..+40%", "inertia_kg_m2=-40%..+40%", "cog_offset_m=0..0.01", "motor_efficiency=0.9..1",
            "wind_speed_m_s=0..3", "wind_gust_std_m_s=0..0.5", "disturbance_scale=0..2", "rate_hz=200,250",
            "position_noise_std_m=0..0.005", "payload_drop_time_s=2..3", "payload_drop_mass_kg=0.1..0.5"]
    spec = CampaignSpec(REALISTIC, runs=6, controllers=("asmc", "geometric"), disturbance="paper", duration_s=4.0,
                        worst=2)
    for v in vary:
        spec = spec.with_variation(parse_vary(v))
    return replace(spec, **kw)


def lines(folder: Path) -> list[dict]:
    """Every valid record line of the store, in file order (a line a kill cut short is not one)."""
    out = []
    for x in (folder / "results.jsonl").read_text().splitlines():
        try:
            out.append(json.loads(x))
        except ValueError:
            pass
    return out


# -- the grammar ----------------------------------------------------------------------------------------
def test_vary_grammar():
    v = parse_vary("mass_kg=-40%..+40%")
    assert (v.kind, v.values, v.relative) == ("range", (-0.4, 0.4), True)
    assert parse_vary("rate_hz=100,250,500").values == (100.0, 250.0, 500.0)
    assert parse_vary("disturbance_scale=2").kind == "fixed"
    assert parse_vary(" wind_speed_m_s = 0..3 ").values == (0.0, 3.0)


@pytest.mark.parametrize("text, expect", [
    ("masss_kg=1..2", "--vary masss_kg: unknown name"),
    ("mass_kg=4..2", "--vary mass_kg: the lower bound 4 is above the upper bound 2"),
    ("mass_kg=-10%..4", "--vary mass_kg: both bounds must be relative"),
    ("mass_kg=heavy", "--vary mass_kg: 'heavy' is not a number"),
    ("mass_kg", "expected NAME=LO..HI"),
    ("rate_hz=100,20%", "--vary rate_hz: the values must be all relative"),
])
def test_vary_errors_name_the_field(text, expect):
    with pytest.raises(ConfigError, match=expect):
        parse_vary(text)


@pytest.mark.parametrize("vary, extra, expect", [
    ("mass_kg=-120%..0%", {}, r"--vary mass_kg=-120%\.\.0%: reaches -0.7, must be > 0"),
    ("motor_efficiency=0.5..1.2", {}, "--vary motor_efficiency=0.5..1.2: reaches 1.2, must be <= 1"),
    ("cog_offset_m=-10%..10%", {}, "--vary cog_offset_m.*relative value needs the scenario's own cog_offset_m"),
    ("disturbance_scale=0..2", {"disturbance": "none"}, "--vary disturbance_scale=0..2: acts on the paper's"),
    ("payload_drop_mass_kg=0.1..0.5", {}, "--vary payload_drop_mass_kg: needs payload_drop_time_s"),
])
def test_impossible_variations_are_refused_naming_the_variation(vary, extra, expect):
    spec = replace(CampaignSpec(REALISTIC, runs=2), **extra).with_variation(parse_vary(vary))
    with pytest.raises(ConfigError, match=expect):
        make_tasks(spec)


def test_campaign_file_errors_name_the_file_and_field(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(f"scenario: {REALISTIC}\nruns: 10\ncontrollers: [asmc, smcc]\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: controllers\[1\]: unknown controller 'smcc'"):
        load_campaign_file(f)
    f.write_text(f"scenario: {REALISTIC}\nvary: {{mass_kg: 4..2}}\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: vary\.mass_kg: the lower bound 4 is above"):
        load_campaign_file(f)
    f.write_text(f"scenario: {REALISTIC}\nruns: 7\nvary: {{mass_kg: -40%..+40%, rate_hz: [200, 250]}}\n")
    spec = load_campaign_file(f)
    assert spec.runs == 7 and [v.text for v in spec.variations] == ["mass_kg=-40%..+40%", "rate_hz=200,250"]


def test_cli_config_error_exits_2(capsys):
    from offboard.cli import main

    assert main(["campaign", "--config", REALISTIC, "--vary", "inertia=1..2"]) == 2
    assert "--vary inertia: unknown name 'inertia' (choose from: mass_kg, inertia_kg_m2" in capsys.readouterr().err


# -- draws ------------------------------------------------------------------------------------------------
def test_draws_are_paired_reproducible_alone_and_independent_of_other_variables():
    spec = small_spec()
    tasks = make_tasks(spec)
    by = {(t["index"], t["controller"]): t for t in tasks}
    for i in range(spec.runs):
        a, g = by[i, "asmc"], by[i, "geometric"]
        assert a["draw"] == g["draw"] and a["scenario"]["sim"]["seed"] == g["scenario"]["sim"]["seed"]
        assert a["scenario"]["vehicle"] == g["scenario"]["vehicle"] and a["id"] != g["id"]
    m = [by[i, "asmc"]["draw"]["mass_kg"] for i in range(spec.runs)]
    assert len(set(m)) == spec.runs and all(2.1 <= x <= 4.9 for x in m)
    # run 4 alone, in a longer campaign, or with one variable fewer: the same draws
    longer = {t["id"]: t for t in make_tasks(replace(spec, runs=20))}
    assert all(t["id"] in longer for t in tasks)
    fewer = make_tasks(replace(spec, variations=spec.variations[:1]))
    assert [t["draw"]["mass_kg"] for t in fewer] == [t["draw"]["mass_kg"] for t in tasks]


# -- executors, resume, reproduction ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory):
    """The small campaign on the local pool, interrupted (Ctrl-C) after 3 runs, then resumed to the end."""
    folder = tmp_path_factory.mktemp("local")
    spec = small_spec()

    def ctrl_c_after_3(done, todo):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, out=folder, workers=2, progress=ctrl_c_after_3, plots=False)
    first = (folder / "results.jsonl").read_bytes()
    stored = len(lines(folder))
    (folder / "results.jsonl").write_bytes(first + b'{"id": "cut short by a ki')  # a kill in mid-write
    summary = run_campaign(spec, out=folder, workers=2)
    return spec, folder, first, stored, summary


def test_an_interrupted_campaign_resumes_without_redoing_finished_runs(local_campaign):
    spec, folder, first, stored, s = local_campaign
    total = 2 * spec.runs
    assert 3 <= stored < total  # Ctrl-C after 3: the runs in flight were finished and stored, the rest cancelled
    c = s["campaign"]
    assert c["reused"] == stored and c["executed"] == total - stored and c["complete"]
    recs = lines(folder)
    assert len(recs) == total and len({r["id"] for r in recs}) == total  # every run exactly once
    assert (folder / "results.jsonl").read_bytes().startswith(first)  # the first session's records untouched
    store = ResultStore(folder)
    assert store.load().keys() == {r["id"] for r in recs} and store.bad_lines == 1  # the cut line, skipped
    again = run_campaign(spec, out=folder, plots=False)
    assert again["campaign"]["executed"] == 0 and again["controllers"] == s["controllers"]


def test_local_pool_and_dask_cluster_give_bit_identical_results(local_campaign, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec, folder, _, _, s = local_campaign
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        d = run_campaign(spec, out=tmp_path, scheduler=cluster.scheduler_address, plots=False)
    assert d["campaign"]["executor"].startswith("Dask scheduler tcp://127.0.0.1:")
    local = {r["id"]: r for r in lines(folder)}
    dask = {r["id"]: r for r in lines(tmp_path)}
    assert local.keys() == dask.keys()
    for k in local:
        assert dask[k]["metrics"] == local[k]["metrics"] and dask[k]["draw"] == local[k]["draw"]
    assert len({r["worker"] for r in dask.values()}) == 2  # both workers flew
    strip = lambda cs: {c: {k: v for k, v in x.items() if k not in ("worst", "mean_run_wall_time_s")}
                        for c, x in cs.items()}
    assert strip(d["controllers"]) == strip(s["controllers"])  # the same statistics


def test_worst_runs_are_scenarios_offboard_sim_reproduces_exactly(local_campaign):
    spec, folder, _, _, s = local_campaign
    recs = {r["id"]: r for r in lines(folder)}
    worst = [w for c in spec.controllers for w in s["controllers"][c]["worst"]]
    assert len(worst) == 2 * spec.worst
    for w in worst[:: spec.worst]:  # the worst of each controller
        assert w["command"].startswith("offboard sim --config ") and w["command"].endswith(Path(w["path"]).name)
        m = simulate(load_scenario(w["path"])).metrics
        for k in NONDETERMINISTIC:
            m.pop(k)
        assert m == recs[w["id"]]["metrics"]


def test_summary_and_json_output(local_campaign, tmp_path, capsys):
    spec, folder, _, _, s = local_campaign
    for c in spec.controllers:
        cs = s["controllers"][c]
        assert cs["runs"] == spec.runs and 0.0 <= cs["success_rate"] <= 1.0
        assert set(cs["max_error_after_settle_m"]) == {"p50", "p90", "p95", "p99", "max"}
    assert sorted(Path(p).name for p in s["plots"]) == sorted(
        ["settling_time_s.png", "max_error_after_settle_m.png", "rmse_last_half_m.png", "mass_estimate_error_kg.png",
         "inertia_estimate_error_pct.png", "saturation_time_pct.png", "max_error_vs_draws.png"])
    from offboard.cli import main

    assert main(["campaign", "--config", REALISTIC, "--runs", "2", "--controller", "asmc", "--duration", "3",
                 "--vary", "mass_kg=-10%..10%", "--workers", "1", "--out", str(tmp_path), "--json", "-q",
                 "--no-plots"]) == 0
    out = json.loads(capsys.readouterr().out)
    a = out["controllers"]["asmc"]
    assert a["runs"] == 2 and {"success_rate", "p95_max_error_after_settle_m"} <= set(a)


# -- the variations the simulator gained for campaigns --------------------------------------------------------
def test_payload_drop_centre_of_gravity_and_disturbance_scale_act_on_the_flight():
    base = load_scenario(REALISTIC).with_overrides(disturbance="paper", duration_s=12.0)
    ref = simulate(base)
    drop = simulate(replace(base, payload_drop={"time_s": 5.0, "mass_kg": 1.0})).metrics
    assert drop["true_mass_kg"] == 2.5 and drop["mass_estimate"] == pytest.approx(2.5, abs=0.1)
    cog = simulate(replace(base, vehicle=replace(base.vehicle, cog_offset_m=(0.02, 0.0, 0.0))))
    assert cog.metrics["ok"] and cog.metrics["max_error_after_settle_m"] < 0.05  # PX4's integrator takes it
    assert not np.array_equal(cog.log["rates_cmd"], ref.log["rates_cmd"])
    strong = simulate(replace(base, disturbance_scale=3.0)).metrics
    assert strong["rmse_last_half_m"] > ref.metrics["rmse_last_half_m"]
