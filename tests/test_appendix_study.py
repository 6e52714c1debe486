"""experiments.appendix_study: the run registry's pairings, the claims' verdicts and the report, on fake results."""

from __future__ import annotations

import json

import numpy as np
import pytest

from appendix_fakes import cell, fake_run  # tests/ is on sys.path (pytest's rootdir-relative import)
from experiments import appendix_claims as claims
from experiments import appendix_paper as paper
from experiments import appendix_report as rep
from experiments import appendix_runs as spec
from experiments import appendix_study as study
from experiments import runner


def test_registry_maps_the_papers_columns_onto_mpe_teams():
    # predator-prey: the paper's agents are the predators (MPE adversaries), its adversaries the prey (MPE good)
    r = spec.RUNS["t3_pp2_maddpg_ddpg"]
    assert (r.agent, r.adversary, r.seeds) == ("maddpg", "ddpg", 3)
    assert "adversary=maddpg" in r.overrides and "good=ddpg" in r.overrides
    assert "scenario.env.num_obstacles=3" in r.overrides and "scenario.env.good_max_speed=2.0" in r.overrides
    # deception and covert communication: the agent column is MPE's good team; 10 seeds
    for name in ("t4_n4_ddpg_maddpg", "t5_ddpg_maddpg"):
        r = spec.RUNS[name]
        assert "good=ddpg" in r.overrides and "adversary=maddpg" in r.overrides and r.seeds == 10
    assert spec.RUNS["t2_n6_ddpg+tuned"].command()[-1] == "algo=tuned"
    assert len([n for n in spec.RUNS if spec.RUNS[n].preset == "faithful"]) == 4 + 8 + 8 + 4
    # the Table 1 preset only where the rewards are distances: not predator-prey
    tuned = {spec.RUNS[n].table for n in spec.RUNS if spec.RUNS[n].preset == "tuned"}
    assert tuned == {"2", "4", "5"} and len([n for n in spec.RUNS if n.endswith("+tuned")]) == 4 + 8 + 4
    # every run composes into a valid training config
    from jaxmarl_pe.config import compose

    for name in ("t2_n6_maddpg", "t3_pp1_ddpg_maddpg", "t4_n2_maddpg_ddpg", "t5_maddpg_maddpg+tuned"):
        cfg = compose(spec.RUNS[name].command()[3:])
        assert cfg.episodes == spec.EPISODES and cfg.num_seeds == spec.RUNS[name].seeds and cfg.devices == 1


def test_claims_are_decided_only_when_their_cells_exist():
    M, D = "maddpg", "ddpg"
    cells = {
        ("crypto", a, b): cell(delta_pct=d, eve_success_pct=e, bob_success_pct=d + e)
        for (a, b), d, e in (((M, M), 44.0, 52.0), ((M, D), 52.0, 44.0), ((D, M), 1.0, 64.0), ((D, D), 25.0, 68.0))
    }
    verdicts = {text: claims.verdict(test, cells) for table, text, test in claims.CLAIMS if table == "5"}
    assert all(verdicts.values())  # the paper's own numbers satisfy its claims
    cells[("crypto", D, D)] = cell(delta_pct=60.0, eve_success_pct=50.0, bob_success_pct=99.0)
    verdicts = {text: claims.verdict(test, cells) for table, text, test in claims.CLAIMS if table == "5"}
    assert list(verdicts.values()) == [True, False, False]
    assert all(claims.verdict(test, {}) is None for _, _, test in claims.CLAIMS)
    # the paper's own Tables 2-4 satisfy every claim made about them
    paper_cells = {key: cell(**vals) for t in ("2", "3", "4") for key, vals in paper.PAPER[t].items()}
    for table, text, test in claims.CLAIMS:
        if table in ("2", "3", "4"):
            assert claims.verdict(test, paper_cells) is True, text


def test_report_writes_tables_from_finished_runs(tmp_path, monkeypatch):
    runs, results = tmp_path / "runs", tmp_path / "results"
    monkeypatch.setattr(spec, "RESULTS", results)
    name = "t5_maddpg_ddpg"
    d = runs / name
    (d / "metrics").mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"scenario": "simple_crypto"}))
    (d / "provenance.json").write_text(json.dumps({"commit": "c", "train_wall_s": 120.0}))
    for actions in spec.EVAL_ACTIONS:
        per_seed = {
            str(s): {"bob_success_pct": 90.0 + s, "eve_success_pct": 50.0, "delta_pct": 40.0 + s} for s in range(3)
        }
        (d / f"eval_{actions}.json").write_text(json.dumps({"per_seed": per_seed}))
    for s in range(3):
        rows = [{"episode": e, "episode/bob_correct": 0.5 + 0.1 * s, "episode/eve_correct": 0.5} for e in (1000, 2000)]
        (d / "metrics" / f"seed_{s}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    rep.report(runs, "cmd", tables=("5",))
    md = (results / "appendix_table5.md").read_text()
    assert "| crypto | MADDPG | DDPG | 10 | 91.0 [" in md and "96.8 / 44.4 / 52.4" in md and "not yet run" in md
    payload = json.loads((results / "appendix_table5.json").read_text())
    assert payload["runs"][name]["stochastic"]["bob_success_pct"]["per_seed"] == [90.0, 91.0, 92.0]
    assert np.isclose(payload["runs"][name]["stochastic"]["delta_pct"]["mean"], 41.0)
    assert (results / "appendix_curves.png").exists() and "| 5 | faithful | 1 / 4 | 2 |" in (
        results / "appendix_study.md"
    ).read_text()
    assert not (results / "appendix_table4.md").exists()  # nothing of Table 4 ran: nothing written
    # the archived record alone (runs/ is not kept between sessions) gives the same report
    import shutil

    shutil.rmtree(runs)
    assert spec.is_done(runs, name) and not spec.is_done(runs, "t5_ddpg_ddpg")
    rep.report(runs, "cmd", tables=("5",))
    assert (results / "appendix_table5.md").read_text() == md


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["list", "--tables", "7"], "unknown table"),
        (["run", "--only", "t9_x"], "unknown run"),
        (["run", "--workers", "0"], "--workers 0"),
    ],
)
def test_bad_arguments_exit_2(argv, needle, capsys):
    assert study.main(argv) == 2
    assert needle in capsys.readouterr().err


def test_table3_compares_the_paper_with_both_readings(tmp_path, monkeypatch):
    # The paper's PP1 11.0 lies at 10 x our touch count: the report compares it with the count and with each
    # predator's episode return (+10 per touch, shared by the team), read from the evaluation's rewards.
    runs, results = tmp_path / "runs", tmp_path / "results"
    monkeypatch.setattr(spec, "RESULTS", results)
    touches = (1.0, 1.1, 1.2)
    d = fake_run(
        runs / "t3_pp1_maddpg_maddpg",
        {
            str(s): {
                "touches_per_episode": t,
                "touches_per_predator": t / 3,
                "touch_steps_per_episode": t,
                "reward/adversary_0": 10 * t,
                "reward/agent_0": -10 * t - 4.0,
            }
            for s, t in enumerate(touches)
        },
    )
    rows = [{"episode": 1000, "episode/touches/0": 0.01, "episode/touches/1": 0.01, "episode/touches/2": 0.02}]
    for s in range(3):
        (d / "metrics" / f"seed_{s}.jsonl").write_text(json.dumps(rows[0]) + "\n")
    rep.report(runs, "cmd", tables=("3",))
    md = (results / "appendix_table3.md").read_text()
    assert "| pp1 | MADDPG | MADDPG | 3 | 1.10 [" in md and "| 11.0 | no | yes | 1.00 1.10 1.20 |" in md
    block = json.loads((results / "appendix_table3.json").read_text())["runs"]["t3_pp1_maddpg_maddpg"]["stochastic"]
    assert np.allclose(block["predator_return"]["per_seed"], [10.0, 11.0, 12.0])


def test_the_early5k_lever_trains_every_deception_pairing_for_5000_episodes_with_every_transition_kept():
    from jaxmarl_pe.config import compose

    levers = sorted(n for n in spec.RUNS if spec.RUNS[n].preset == "early5k")
    assert levers == sorted(f"t4_n{n}_{a}_{b}+early5k" for n in (2, 4) for a in spec.ALGOS for b in spec.ALGOS)
    cmd = spec.RUNS["t4_n4_maddpg_ddpg+early5k"].command()
    assert [a for a in cmd if a.startswith("episodes=")] == ["episodes=5000"]  # the lever's budget, once
    cfg = compose(cmd[3:])
    assert cfg.episodes * 25 == cfg.buffer_size == 125000 and cfg.checkpoint_every == 2500  # nothing is evicted
    assert spec.RUNS["t4_n4_maddpg_ddpg"].command()[4] == f"episodes={spec.EPISODES}"  # the faithful run's


def test_the_goalonly_lever_drops_the_adversary_term_on_one_run_of_each_kind_of_decline():
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.envs import make

    levers = sorted(n for n in spec.RUNS if spec.RUNS[n].preset == "goalonly")
    assert levers == ["t4_n2_ddpg_ddpg+goalonly", "t4_n2_maddpg_maddpg+goalonly"]
    lever, faithful = (compose(spec.RUNS[n].command()[3:]) for n in ("t4_n2_ddpg_ddpg+goalonly", "t4_n2_ddpg_ddpg"))
    assert lever.env == {**faithful.env, "adversary_term": False} and faithful.env["adversary_term"] is True
    assert lever.episodes == faithful.episodes == spec.EPISODES  # the same budget: only the reward differs
    assert not make(lever.scenario, **lever.env).adversary_term


def test_the_hsqrt10_lever_is_the_preset_at_openais_lr_on_the_pairing_it_collapses():
    from jaxmarl_pe.config import compose

    assert sorted(n for n in spec.RUNS if spec.RUNS[n].preset == "hsqrt10") == ["t4_n2_ddpg_ddpg+hsqrt10"]
    lever, tuned, faithful = (
        compose(spec.RUNS[f"t4_n2_ddpg_ddpg{s}"].command()[3:]).to_dict() for s in ("+hsqrt10", "+tuned", "")
    )
    assert lever["learner"] == {**tuned["learner"], "lr": faithful["learner"]["lr"]} and tuned["learner"]["lr"] == 0.005
    assert lever["learner"] != faithful["learner"]  # h(Q) and the reward x10 are on
    assert {k: v for k, v in lever.items() if k != "learner"} == {k: v for k, v in tuned.items() if k != "learner"}


def test_the_lr5e3_lever_is_the_faithful_run_at_the_presets_lr_and_nothing_else():
    from jaxmarl_pe.config import compose

    assert sorted(n for n in spec.RUNS if spec.RUNS[n].preset == "lr5e3") == ["t4_n2_ddpg_ddpg+lr5e3"]
    lever, tuned, faithful = (
        compose(spec.RUNS[f"t4_n2_ddpg_ddpg{s}"].command()[3:]).to_dict() for s in ("+lr5e3", "+tuned", "")
    )
    assert lever["learner"] == {**faithful["learner"], "lr": tuned["learner"]["lr"]} and lever["learner"]["lr"] == 0.005
    assert lever["learner"] != tuned["learner"]  # no h(Q), no reward x10
    assert {k: v for k, v in lever.items() if k != "learner"} == {k: v for k, v in faithful.items() if k != "learner"}


def test_a_smoke_budget_shortens_a_levers_runs_too(monkeypatch):
    monkeypatch.setattr(spec, "EPISODES", 200)  # as `--episodes 200` sets it
    assert spec.RUNS["t4_n2_maddpg_ddpg+early5k"].episodes == spec.RUNS["t4_n2_maddpg_ddpg"].episodes == 200
    monkeypatch.setattr(spec, "EPISODES", 60000)
    assert spec.RUNS["t4_n2_maddpg_ddpg+early5k"].episodes == 5000


def test_the_accel5_lever_runs_only_pp2s_deciding_pair_and_stays_out_of_the_claims(tmp_path, monkeypatch):
    levers = sorted(n for n in spec.RUNS if spec.RUNS[n].preset == "accel5")
    assert levers == ["t3_pp2_ddpg_maddpg+accel5", "t3_pp2_maddpg_ddpg+accel5"]
    cmd = spec.RUNS["t3_pp2_maddpg_ddpg+accel5"].command()
    assert cmd[-1] == "scenario.env.good_accel=5" and "scenario.env.good_max_speed=2.0" in cmd
    from jaxmarl_pe.config import compose

    assert compose(cmd[3:]).env["good_accel"] == 5
    # `all` takes the faithful runs by default: no lever among them; a lever sorts after every faithful run
    assert all(spec.RUNS[n].preset == "faithful" for n in spec.ordered(spec.RUNS)[:24])
    # a lever's result is a row of its own, and never one of the cells the paper's orderings are judged on
    runs, results = tmp_path / "runs", tmp_path / "results"
    monkeypatch.setattr(spec, "RESULTS", results)
    d = fake_run(
        runs / "t3_pp2_maddpg_ddpg+accel5",
        {
            str(s): {
                "touches_per_episode": 0.3,
                "touches_per_predator": 0.1,
                "touch_steps_per_episode": 0.3,
                "reward/adversary_0": 3.0,
            }
            for s in range(3)
        },
    )
    (d / "metrics" / "seed_0.jsonl").write_text(json.dumps({"episode": 1000, "episode/touches/0": 0.01}) + "\n")
    monkeypatch.setattr(spec, "archive_path", lambda name: tmp_path / "none" / f"{name}.json")
    rep.report(runs, "cmd", tables=("3",))
    md = (results / "appendix_table3.md").read_text()
    assert "## accel5 (`scenario.env.good_accel=5`, PP2's prey reaches 2.0" in md
    assert "| pp2 | MADDPG | DDPG | 3 | 0.30 [" in md and "| claim | reproduced |" in md
    out = json.loads((results / "appendix_table3.json").read_text())
    assert all(c["reproduced"] is None for c in out["claims"])  # the lever's row decides nothing
    lever = out["claims_by_preset"]["accel5"]  # shown apart: the same claims on the lever's cells, one still open
    assert [c["claim"] for c in lever] == [c["claim"] for c in out["claims"]] and lever[2]["reproduced"] is None
    # the lever runs PP2's deciding pair only: that claim can be decided on its rows, PP1's two cannot
    assert [c["in_preset"] for c in lever] == [False, False, True]
    assert "| pp1: MADDPG predators vs DDPG prey get the most touches of the four pairings (16.1) | not among" in md
    assert (
        "| pp2: MADDPG predators catch DDPG prey more than DDPG predators catch MADDPG prey (0.405 vs 0.298) | "
        "not yet run |" in md
    )
    assert "The same orderings on the `accel5` rows (shown apart: the faithful verdicts above stand)" in md
    assert "| 3 | accel5 | 1 / 2 |" in (results / "appendix_study.md").read_text()


def test_a_report_of_one_table_keeps_the_other_tables_verdicts(tmp_path, monkeypatch):
    runs, results = tmp_path / "runs", tmp_path / "results"
    monkeypatch.setattr(spec, "RESULTS", results)
    monkeypatch.setattr(spec, "archive_path", lambda name: tmp_path / "none" / f"{name}.json")
    for (_, ag, adv), vals in paper.PAPER["5"].items():  # Table 5 finished, with the paper's own numbers
        fake_run(runs / f"t5_{ag}_{adv}", {str(s): vals for s in range(3)}, scenario="simple_crypto")
    fake_run(
        runs / "t3_pp1_maddpg_maddpg",
        {str(s): {"touches_per_episode": 1.0, "reward/adversary_0": 10.0} for s in range(3)},
    )
    for d in runs.iterdir():
        (d / "metrics" / "seed_0.jsonl").write_text(json.dumps({"episode": 1000}) + "\n")
    rep.report(runs, "cmd", tables=("3",))
    status = (results / "appendix_study.md").read_text()
    assert "| 5 | faithful | 4 / 4 | 4 | 3 / 3 / 3 |" in status and "| 3 | faithful | 1 / 8 | 1 | 0 / 0 / 3 |" in status
    # Fig. 3 (left) is drawn from every table's finished runs, not only the reported one's
    fig = json.loads((results / "appendix_fig3_left.json").read_text())
    assert [e["setting"] for e in fig["environments"]] == ["crypto"]
    assert (results / "appendix_fig3_left.png").exists()
    assert (
        "| covert communication (Δ) | `delta_pct` | 44.4 / 52.4 / 1 / 25.1 |"
        in (results / "appendix_fig3_left.md").read_text()
    )


def test_fig3_normalises_ours_and_the_papers_apart_over_the_four_pairings():
    M, D = "maddpg", "ddpg"
    deltas = {(M, M): 50.0, (M, D): 30.0, (D, M): 10.0, (D, D): 20.0}
    cells = {("crypto", a, b): cell(delta_pct=v) for (a, b), v in deltas.items()}
    partial = {("N=2", M, M): cell(delta_pct=1.0)}  # deception N=2 has one pairing: no bars
    [env] = claims.fig3_scores({"5": cells, "4": partial})
    assert env["pairs"] == [[M, M], [M, D], [D, M], [D, D]] and env["ours"] == [50.0, 30.0, 10.0, 20.0]
    assert np.allclose(env["ours_norm"], [1.0, 0.5, 0.0, 0.25])
    # the paper's crypto deltas 44.4, 52.4, 1.0, 25.1: min 1.0, range 51.4
    assert np.allclose(env["paper_norm"], [43.4 / 51.4, 1.0, 0.0, 24.1 / 51.4])
    assert env["maddpg_beats_ddpg"] and claims.fig3_scores({}) == []
    cells[("crypto", D, M)] = cell(delta_pct=35.0)  # DDPG agents now beat the MADDPG adversary by more
    assert not claims.fig3_scores({"5": cells})[0]["maddpg_beats_ddpg"]
    # the paper's own values satisfy the caption's claim in every environment of the figure
    paper_cells = {t: {k: cell(**v) for k, v in paper.PAPER[t].items()} for t in ("3", "4", "5")}
    assert all(e["maddpg_beats_ddpg"] for e in claims.fig3_scores(paper_cells))
    assert len(claims.fig3_scores(paper_cells)) == 5


def test_a_preset_that_has_no_runs_in_the_tables_is_one_line(tmp_path, capsys):
    assert study.main(["run", "--tables", "3", "--preset", "tuned", "--runs", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--preset tuned" in err[0] and "tables 2, 4, 5" in err[0]
    assert not (tmp_path / "runs").exists()


def test_a_runs_training_time_counts_its_interrupted_attempts():
    # provenance holds the final attempt's wall time only; the logged iterations cover every attempt
    assert rep.train_s({"logged_train_s": 3600.0, "provenance": {"train_wall_s": 60.0}}) == 3600.0
    assert rep.train_s({"logged_train_s": None, "provenance": {"train_wall_s": 60.0}}) == 60.0


def test_a_stopped_run_ends_the_pool_and_starts_nothing_more(tmp_path, monkeypatch):
    """A worker whose trainer was stopped by a signal (exit STOPPED) ends the pool: the runs still waiting are not
    started, and the stopped run is reported apart from the failed ones."""
    started = []

    class FakeProc:
        def __init__(self, cmd, **kwargs):
            self.name = cmd[cmd.index("--only") + 1]
            started.append(self.name)
            self.returncode = None

        def poll(self):
            self.returncode = runner.STOPPED
            return self.returncode

    monkeypatch.setattr(runner.subprocess, "Popen", FakeProc)
    monkeypatch.setattr(runner.time, "sleep", lambda s: None)
    monkeypatch.setattr(spec, "archive_path", lambda name: tmp_path / "none" / f"{name}.json")  # none recorded
    _free_disk(monkeypatch, 1000.0)
    names = ["t4_n4_maddpg_maddpg", "t4_n4_maddpg_ddpg", "t4_n4_ddpg_maddpg"]  # not finished
    failed, stopped = runner.run_pool(study.pool(tmp_path), tmp_path, spec.ordered(names), 1, 100.0)
    assert started == stopped == [spec.ordered(names)[0]] and failed == []
    assert runner.STOPPED == 4


def _free_disk(monkeypatch, gib):
    import collections

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(runner.shutil, "disk_usage", lambda path: usage(0, 0, int(gib * 2**30)))


def test_a_run_that_may_not_fit_the_disk_waits_or_is_not_started(tmp_path, monkeypatch, capsys):
    """Deception N = 4 may need 2 x 7.7 GiB + the margin for its two checkpoints: with 20 GiB free the second run
    waits for the first, with 40 both go side by side, and with 10 and nothing active neither starts."""
    started, alive, peaks = [], [], []

    class FakeProc:
        def __init__(self, cmd, **kwargs):
            started.append(cmd[cmd.index("--only") + 1])
            alive.append(self)
            peaks.append(len(alive))  # how many run at once when this one starts
            self.returncode = None

        def poll(self):
            if self.returncode is None:
                self.returncode = 0
                alive.remove(self)
            return 0

    monkeypatch.setattr(runner.subprocess, "Popen", FakeProc)
    monkeypatch.setattr(runner.time, "sleep", lambda s: None)
    monkeypatch.setattr(spec, "archive_path", lambda name: tmp_path / "none" / f"{name}.json")  # none recorded
    names = ["t4_n4_maddpg_maddpg", "t4_n4_maddpg_ddpg"]
    assert 25 < runner.disk_need_gib(spec.replay_gib(names[0]), tmp_path / "absent") < 26  # 3 x 7.7 + 2
    for free, expected in ((30.0, [1, 1]), (55.0, [1, 2])):
        started.clear(), peaks.clear()
        _free_disk(monkeypatch, free)
        assert runner.run_pool(study.pool(tmp_path), tmp_path, spec.ordered(names), 2, 100.0) == ([], [])
        assert started == spec.ordered(names) and peaks == expected, free
    started.clear()
    _free_disk(monkeypatch, 10.0)
    failed, stopped = runner.run_pool(study.pool(tmp_path), tmp_path, spec.ordered(names), 2, 100.0)
    assert started == [] and failed == spec.ordered(names) and stopped == []
    assert "not started: its checkpoints may need 25.1 GiB of disk and 10.0 GiB are free" in capsys.readouterr().out


def test_list_gives_each_runs_replay_and_on_request_its_update_cost(monkeypatch, capsys):
    monkeypatch.setattr(spec, "update_gflop", lambda name: {"t4_n4_maddpg_maddpg": 1.099}[name])
    assert study.main(["list", "--only", "t4_n4_maddpg_maddpg", "--flops"]) == 0
    out = capsys.readouterr().out
    assert "num_seeds=10" in out and "[7.7 GiB replay, 1.099 GFLOP per update round and seed]" in out
    assert study.main(["list", "--only", "t4_n4_maddpg_maddpg"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("[7.7 GiB replay]")


def test_the_scheduler_counts_a_run_at_its_resume_peak():
    """A resume reads a leaf at a time: a run is counted as its replay, its largest replay leaf and PROCESS_GIB.
    Deception N = 4 (7.7 GiB of replay, obs and next_obs of the good agents 2.7 GiB each) then fits beside an
    N = 2 run within the default 20 GiB, though not beside another N = 4 run."""
    n4, n2 = "t4_n4_maddpg_maddpg", "t4_n2_maddpg_maddpg+tuned"
    assert spec.largest_leaf_gib(n4) == pytest.approx(2.68, abs=0.01)
    assert spec.memory_gib(n4) == pytest.approx(spec.replay_gib(n4) + 2.68 + spec.PROCESS_GIB, abs=0.01)
    assert spec.memory_gib(n4) + spec.memory_gib(n2) < 20.0 < 2 * spec.memory_gib(n4)


def test_a_finished_run_is_recorded_before_its_replay_is_dropped(tmp_path, monkeypatch):
    done = []
    monkeypatch.setattr(runner, "train_and_evaluate", lambda d, args, evals, resume: done.append(("train", resume)))
    monkeypatch.setattr(spec, "record", lambda runs, name: done.append(("record", name)))
    monkeypatch.setattr(runner, "drop_replay", lambda d: done.append(("drop", d)))
    study.run_one(tmp_path, "t5_maddpg_ddpg")
    assert done == [("train", True), ("record", "t5_maddpg_ddpg"), ("drop", tmp_path / "t5_maddpg_ddpg")]
