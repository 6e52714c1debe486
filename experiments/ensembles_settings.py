"""The ensembles study's settings and claims: each setting's scenario, K, metric and the paper's Table 6 cells,
which MPE team is the paper's Adv., the paired comparisons behind "ensembles are stronger in both roles" and their
tally, each sub-policy scored apart, and Fig. 3 (right)'s scores."""

from __future__ import annotations

import numpy as np

from experiments.figures import minmax
from jaxmarl_pe.stats import bootstrap_ci

SETTINGS = {
    "ka": {
        "scenario": "simple_push",
        "env": [],
        "K": 3,
        "metric": "adversary_goal_frames",
        "paper_adv": "adversary",
        "adv_better": "higher",
        "label": "keep-away (N=M=1): frames the adversary is at the goal",
        "paper": {("S", "S"): 7.94, ("S", "E"): 7.74, ("E", "S"): 8.35, ("E", "E"): 8.11},
    },
    "pd": {
        "scenario": "simple_adversary",
        "env": ["scenario.env.N=2"],
        "K": 3,
        "metric": "adversary_goal_frames",
        "paper_adv": "adversary",
        "adv_better": "higher",
        "label": "physical deception (N=2): frames the adversary is at the goal",
        "paper": {("S", "S"): 4.25, ("S", "E"): 4.10, ("E", "S"): 5.55, ("E", "E"): 4.44},
    },
    "pp": {
        "scenario": "simple_tag",
        "env": ["scenario.env.num_obstacles=1"],
        "K": 2,
        "metric": "touches_per_episode",
        "paper_adv": "good",
        "adv_better": "lower",
        "label": "predator-prey (N=4, L=1): touches per episode (the paper's Adv. is the prey)",
        "paper": {("S", "S"): 0.201, ("S", "E"): 0.211, ("E", "S"): 0.125, ("E", "E"): 0.17},
    },
    "pp2017": {
        "scenario": "ensemble_tag",
        "env": [],
        "K": 2,
        "metric": "caught_frames_per_episode",
        "paper_adv": "adversary",
        "adv_better": "lower",
        "label": "predator-prey as the authors ran it (ensemble_tag: 4 predators, 1 prey, 1 obstacle): "
        "frames per episode the prey is caught",
        "paper": {("S", "S"): 0.201, ("S", "E"): 0.211, ("E", "S"): 0.125, ("E", "E"): 0.17},
    },
}
# paper cells are keyed (Adv. kind, AG. kind): ("E", "S") = ensemble adversaries against single agents


def team_runs(setting: str, adv_kind: str, ag_kind: str) -> tuple[str, str]:
    """(run supplying MPE's good team, run supplying MPE's adversaries) of the paper's cell (Adv. kind, AG. kind)."""
    if SETTINGS[setting]["paper_adv"] == "adversary":
        return ag_kind, adv_kind
    return adv_kind, ag_kind  # pp: the paper's adversary is MPE's good team (the prey)


def _cells(rec: dict | None) -> dict | None:
    """{(Adv. kind, AG. kind): per-seed metric values} of a setting's record, or None when it has none."""
    if rec is None:
        return None
    s, cells = SETTINGS[rec["setting"]], {}
    for adv_kind in ("S", "E"):
        for ag_kind in ("S", "E"):
            good, adv = team_runs(rec["setting"], adv_kind, ag_kind)
            per_seed = rec["cross_play"][f"{good}_v_{adv}"]["per_seed"]
            # cross-play keys are "<good seed>/<adversary seed>" (seed k v seed k); the pilot's rebuilt records "<k>"
            cells[(adv_kind, ag_kind)] = [
                v[s["metric"]] for _, v in sorted(per_seed.items(), key=lambda x: int(x[0].split("/")[0]))
            ]
    return cells


def claims(setting: str, cells: dict) -> list[dict]:
    """The paper's four comparisons of one setting: ensembles stronger as Adv. and as AG."""
    sign = 1.0 if SETTINGS[setting]["adv_better"] == "higher" else -1.0  # + when the metric favours the Adv.
    paper = SETTINGS[setting]["paper"]
    rows = []
    for role, (better, worse), against in (
        ("Adv.", (("E", "S"), ("S", "S")), "single AG."),
        ("Adv.", (("E", "E"), ("S", "E")), "ensemble AG."),
        ("AG.", (("S", "E"), ("S", "S")), "single Adv."),
        ("AG.", (("E", "E"), ("E", "S")), "ensemble Adv."),
    ):
        # the advantage of the ensemble in its role, in metric units signed so that > 0 means the ensemble is better
        role_sign = sign if role == "Adv." else -sign
        diff = role_sign * (np.asarray(cells[better]) - np.asarray(cells[worse]))
        lo, hi = bootstrap_ci(diff)  # paired: seed k against seed k
        paper_diff = role_sign * (paper[better] - paper[worse])
        verdict = "reproduced" if lo > 0 else ("same sign, not significant" if diff.mean() > 0 else "not reproduced")
        rows.append(
            {
                "role": role,
                "against": against,
                "ensemble_cell": better,
                "single_cell": worse,
                "advantage_mean": float(diff.mean()),
                "advantage_ci95": [lo, hi],
                "paper_advantage": paper_diff,
                "paper_holds": bool(paper_diff > 0),
                "verdict": verdict,
            }
        )
    return rows


def tally(claim_rows: dict) -> dict:
    """The paper's claim, "ensembles are stronger in both roles", over every finished setting: `claim_rows` is
    {setting: `claims(...)` rows}. Per role and in all, how many comparisons there are, how many have the
    ensemble's sign (advantage > 0), how many are significant for it (interval above 0) and how many significantly
    against it (interval below 0). The claim is "reproduced" only when every comparison is significant for the
    ensemble; "in direction" when some are and none is significantly against it; "mixed" when some are
    significant each way; else "not reproduced" (none significant for it)."""

    def count(rows):
        return {
            "comparisons": len(rows),
            "ensemble_sign": sum(r["advantage_mean"] > 0 for r in rows),
            "significant_for": sum(r["advantage_ci95"][0] > 0 for r in rows),
            "significant_against": sum(r["advantage_ci95"][1] < 0 for r in rows),
        }

    rows = [r for setting_rows in claim_rows.values() for r in setting_rows]
    out = {"all": count(rows), **{role: count([r for r in rows if r["role"] == role]) for role in ("Adv.", "AG.")}}
    a = out["all"]
    out["verdict"] = (
        "reproduced"
        if a["comparisons"] and a["significant_for"] == a["comparisons"]
        else "not reproduced"
        if not a["significant_for"]
        else "mixed"
        if a["significant_against"]
        else "in direction"
    )
    return out


def sub_policies(rec: dict) -> list[dict]:
    """Each ensemble's sub-policies scored apart against a single-policy opponent (the cross-play's episodes split
    by the sub-policy they drew), beside the single policy in the same role: is any sub-policy stronger than the
    single policy, though the mixture is not? [] for a record whose cross-play predates the split."""
    setting = rec["setting"]
    s = SETTINGS[setting]
    sign = 1.0 if s["adv_better"] == "higher" else -1.0
    rows = []
    for role, ens_cell, single_cell in (("Adv.", ("E", "S"), ("S", "S")), ("AG.", ("S", "E"), ("S", "S"))):
        team = s["paper_adv"] if role == "Adv." else ("good" if s["paper_adv"] == "adversary" else "adversary")
        ens = rec["cross_play"]["{}_v_{}".format(*team_runs(setting, *ens_cell))]["per_seed"]
        single = rec["cross_play"]["{}_v_{}".format(*team_runs(setting, *single_cell))]["per_seed"]
        seeds = sorted(ens, key=lambda x: int(x.split("/")[0]))
        if not all(f"by_sub_policy/{team}" in ens[k] for k in seeds):
            return []
        role_sign = sign if role == "Adv." else -sign  # > 0: better for the ensemble's role
        per_seed = [
            {
                "sub_policies": [v[s["metric"]] for _, v in sorted(ens[k][f"by_sub_policy/{team}"].items())],
                "ensemble": ens[k][s["metric"]],
                "single": single[k][s["metric"]],
            }
            for k in seeds
        ]
        best_beats = sum(max(role_sign * (x - r["single"]) for x in r["sub_policies"]) > 0 for r in per_seed)
        rows.append(
            {
                "role": role,
                "ensemble_cell": ens_cell,
                "single_cell": single_cell,
                "team": team,
                "per_seed": per_seed,
                "seeds_best_sub_policy_beats_single": int(best_beats),
            }
        )
    return rows


FIG3_ORDER = (("S", "S"), ("E", "S"), ("S", "E"), ("E", "E"))  # (Adv., AG.) kinds, Fig. 3 (right)'s bar order


def fig3_scores(settings: dict) -> dict:
    """Fig. 3 (right)'s numbers. settings: {setting: report block with "cells" {"<Adv>.Adv v <AG>.AG": {"mean"}}}.
    Returns {setting: {"order": [[adv, ag] kinds], "ours": [4], "paper": [4], "ours_norm": [4], "paper_norm": [4]}}
    in FIG3_ORDER. The score is the paper's agent's: the metric, negated where the adversary wants it higher; each
    `_norm` is min-max over the four pairings, ours and the paper's apart (the paper does not define its own)."""
    out = {}
    for setting, block in settings.items():
        s = SETTINGS[setting]
        sign = -1.0 if s["adv_better"] == "higher" else 1.0
        ours = [float(block["cells"][f"{a}.Adv v {g}.AG"]["mean"]) for a, g in FIG3_ORDER]
        paper = [float(s["paper"][(a, g)]) for a, g in FIG3_ORDER]
        out[setting] = {
            "order": [list(k) for k in FIG3_ORDER],
            "ours": ours,
            "paper": paper,
            "ours_norm": minmax([sign * v for v in ours]),
            "paper_norm": minmax([sign * v for v in paper]),
        }
    return out
