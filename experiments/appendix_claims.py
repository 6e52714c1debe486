"""The appendix study's claims: each ordering the paper claims, as a test on the finished cells, its verdict (yes,
no, or open while a cell it needs has not run), and Fig. 3 (left)'s claim that MADDPG beats DDPG head to head."""

from __future__ import annotations

import collections

from experiments.appendix_paper import FIG3, PAPER, D, M
from experiments.appendix_runs import ALGOS, RUNS
from experiments.figures import minmax


class Missing(Exception):
    """A claim needs a cell that has not run yet."""


def _claims():
    """Each claimed ordering of the paper: (table, description, test(cells) -> bool); tests raise Missing."""

    def get(cells, setting, ag, adv, metric):
        if (setting, ag, adv) not in cells:
            raise Missing
        return cells[(setting, ag, adv)][metric]["mean"]

    pairs = [(a, b) for a in ALGOS for b in ALGOS]
    claims = []
    for n in ("N=3", "N=6"):
        for metric in ("avg_dist", "collisions_per_episode"):
            claims.append(
                (
                    "2",
                    f"{n}: MADDPG has a smaller {metric} than DDPG",
                    lambda c, n=n, m=metric: get(c, n, M, None, m) < get(c, n, D, None, m),
                )
            )
    claims.append(
        (
            "3",
            "pp1: MADDPG predators vs DDPG prey get the most touches of the four pairings (16.1)",
            lambda c: max(pairs, key=lambda p: get(c, "pp1", *p, "touches_per_episode")) == (M, D),
        )
    )
    for pp, a, b in (("pp1", 16.1, 10.3), ("pp2", 0.405, 0.298)):
        claims.append(
            (
                "3",
                f"{pp}: MADDPG predators catch DDPG prey more than DDPG predators catch MADDPG prey ({a} vs {b})",
                lambda c, pp=pp: get(c, pp, M, D, "touches_per_episode") > get(c, pp, D, M, "touches_per_episode"),
            )
        )
    for n in ("N=2", "N=4"):
        claims.append(
            (
                "4",
                f"{n}: MADDPG agents have a larger AG succ than DDPG agents against either adversary",
                lambda c, n=n: all(
                    get(c, n, M, b, "good_success_pct") > get(c, n, D, b, "good_success_pct") for b in ALGOS
                ),
            )
        )
        claims.append(
            (
                "4",
                f"{n}: DDPG agents deceive MADDPG adversaries less than MADDPG agents do (Δ)",
                lambda c, n=n: get(c, n, D, M, "delta_pct") < get(c, n, M, M, "delta_pct"),
            )
        )
    claims.append(
        (
            "4",
            "N=2: the adversary is least successful as DDPG against MADDPG agents (16.4%)",
            lambda c: min(pairs, key=lambda p: get(c, "N=2", *p, "adversary_success_pct")) == (M, D),
        )
    )
    claims.append(
        (
            "4",
            "N=4: DDPG agents do not deceive DDPG adversaries (Δ < 0, paper -17.4)",
            lambda c: get(c, "N=4", D, D, "delta_pct") < 0,
        )
    )
    claims.append(
        (
            "5",
            "Bob beats Eve (Δ > 0) in all four pairings",
            lambda c: all(get(c, "crypto", a, b, "delta_pct") > 0 for a, b in pairs),
        )
    )
    claims.append(
        (
            "5",
            "MADDPG Alice and Bob get a larger Δ than DDPG ones against the same Eve",
            lambda c: all(get(c, "crypto", M, b, "delta_pct") > get(c, "crypto", D, b, "delta_pct") for b in ALGOS),
        )
    )
    claims.append(
        (
            "5",
            "only MADDPG Alice keeps Eve near chance: Eve's succ is nearer 50% against MADDPG Alice than "
            "against DDPG Alice, for either Eve",
            lambda c: all(
                abs(get(c, "crypto", M, b, "eve_success_pct") - 50)
                < abs(get(c, "crypto", D, b, "eve_success_pct") - 50)
                for b in ALGOS
            ),
        )
    )
    return claims


def verdict(test, cells):
    """True / False, or None while a cell the claim needs has not run."""
    try:
        return bool(test(cells))
    except Missing:
        return None


def covers(test, preset) -> bool:
    """Whether the preset's planned runs hold every cell the claim's test needs (a lever runs only a few cells).

    Each planned cell is a stand-in whose every metric has mean 0.0: only which cells exist matters here."""
    planned = {
        (r.setting, r.agent, r.adversary): collections.defaultdict(lambda: {"mean": 0.0})
        for r in RUNS.values()
        if r.preset == preset
    }
    return verdict(test, planned) is not None


def verdict_text(v, covered: bool = True) -> str:
    """A claim's cell in the markdown: yes / no, 'not yet run', or 'not among this preset's runs'."""
    return "not among this preset's runs" if not covered else "not yet run" if v is None else "yes" if v else "no"


CLAIMS = _claims()


def tally(table: str, cells: dict, preset: str) -> dict:
    """How many of `table`'s claims hold on `cells` (one preset's finished cells, `preset` naming it):
    {"reproduced": those that hold, "decided": those whose cells have all finished, "covered": those the preset's
    planned runs can decide (`covers`; every claim for the faithful rows), "all": the table's claims}."""
    tests = [test for t, _, test in CLAIMS if t == table]
    verdicts = [verdict(test, cells) for test in tests]
    return {
        "reproduced": sum(v is True for v in verdicts),
        "decided": sum(v is not None for v in verdicts),
        "covered": sum(covers(test, preset) for test in tests),
        "all": len(tests),
    }


def tally_text(count: dict) -> str:
    """A `tally` in the status page: reproduced / decided / covered."""
    return f"{count['reproduced']} / {count['decided']} / {count['covered']}"


def fig3_scores(faithful: dict) -> list:
    """Fig. 3 (left)'s numbers. faithful: {table: {(setting, agent, adversary): stochastic summary}}. Returns one
    entry per environment of FIG3 whose four pairings have all finished, in FIG3's order:
    {"table", "setting", "metric", "label", "pairs": [[agent, adversary], ...] (ALGOS x ALGOS),
    "ours": [4 means], "paper": [4 values], "ours_norm": [4], "paper_norm": [4], "maddpg_beats_ddpg": bool}.
    maddpg_beats_ddpg is the caption's claim for that environment: MADDPG agents against DDPG adversaries score
    higher than DDPG agents against MADDPG adversaries (ours; the paper's own values satisfy it). Each `_norm` is
    min-max over the four pairings of that environment, (v - min) / (max - min), higher better for the paper's agent,
    ours and the paper's apart; the paper does not define its normalisation."""
    pairs = [(a, b) for a in ALGOS for b in ALGOS]
    out = []
    for t, s, m, label in FIG3:
        cells = faithful.get(t, {})
        if not all((s, a, b) in cells for a, b in pairs):
            continue
        ours = [float(cells[(s, a, b)][m]["mean"]) for a, b in pairs]
        paper = [float(PAPER[t][(s, a, b)][m]) for a, b in pairs]
        out.append(
            {
                "table": t,
                "setting": s,
                "metric": m,
                "label": label,
                "pairs": [list(p) for p in pairs],
                "ours": ours,
                "paper": paper,
                "ours_norm": minmax(ours),
                "paper_norm": minmax(paper),
                "maddpg_beats_ddpg": ours[1] > ours[2],
            }
        )  # MADDPG v DDPG above DDPG v MADDPG
    return out
