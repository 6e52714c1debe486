"""The update round's own dots, timed alone: the "shape fraction" of benchmarks/train_throughput.py.

`update_dot_profile` compiles one update round (`compile_update_round`), walks its optimized HLO (`parse_hlo_dots`:
every `dot`, also those inside fusion computations, e.g. YNNPACK's `ynn_fusion`, with its operand shapes, batch and
contracting dims, counted as often as its computation runs), times every distinct dot standalone in a jitted chain
(`dot_time`, so dispatch does not count) and sums shape time x count into the ideal dot time of one round; it also
times one round alone (`round_time`: a jitted loop of update rounds, nothing else). `profile_markdown` writes the
per-scenario table of train_throughput's report from these profiles.
"""

from __future__ import annotations

import math
import re
import time

import jax
import jax.numpy as jnp
import numpy as np


def compile_update_round(tr, compiler_options: dict | None = None):
    """One update round (every agent's critic and actor step) on the initial buffer, lowered and compiled:
    (lowered, compiled). Lowered from the shapes of `tr.init` (nothing is run). The buffer's fill level only
    changes which indices are sampled, not the cost. compiler_options: XLA options for this compile only."""
    key = jax.random.key(0)
    runner = jax.eval_shape(tr.init, key)

    def one_round(learners, key):  # the learner draws its minibatches from the replay in its state
        return tr.learner.update(key, learners, 0, 1)[0]

    lowered = jax.jit(one_round).lower(runner.learners, key)
    return lowered, lowered.compile(compiler_options) if compiler_options else lowered.compile()


def flops_of(compiled) -> float:
    """XLA cost analysis FLOPs of a compiled program (nan when the backend does not count them)."""
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float((cost or {}).get("flops", float("nan")))


# --- parse_hlo_dots: an HLO module's dots, each counted as often as its computation runs ---------
# a computation's header: `%name (params) -> shape {` (optimized HLO) or `name {` (lowered, pre-optimisation)
_COMPUTATION = re.compile(r"^(?:ENTRY\s+)?%?([\w.\-]+)\s*(?:\(.*\)\s*->\s*.*)?\{\s*$")
_INSTRUCTION = re.compile(r"^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=\s*(\w+)\[([\d,]*)\]\S*\s+([\w\-]+)\((.*)$")
_CALLEE = re.compile(
    r"\b(calls|to_apply|body|condition|true_computation|false_computation|branch_computations)"
    r"=(\{[^}]*\}|%?[\w.\-]+)"
)
_TRIP_COUNT = re.compile(r'known_trip_count"?\s*:\s*\{\s*"?n"?\s*:\s*"?(\d+)')
_OPERAND = re.compile(r"^\s*(?:(\w+)\[([\d,]*)\]\S*\s+)?%?([\w.\-]+)\s*$")


def _dims(text: str) -> tuple:
    return tuple(int(d) for d in text.split(",") if d.strip())


def _attr_dims(line: str, name: str) -> tuple:
    m = re.search(rf"\b{name}=\{{([\d,]*)\}}", line)
    return _dims(m.group(1)) if m else ()


def _split_operands(args: str) -> list:
    """The operand list of `op(a, b), attrs...` (args = the text after `op(`), split at top-level commas."""
    depth, out, cur = 0, [], ""
    for ch in args:
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            if depth == 0:
                break
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    return out + [cur] if cur.strip() else out


def parse_hlo_dots(hlo_text: str) -> dict:
    """Every dot of an HLO module's text (`compiled.as_text()` or `lowered.as_text(dialect="hlo")`).

    Returns {"dots": [...], "unknown_trip_counts": n, "conditional_branches": n, "unresolved": n,
    "custom_calls": {target: n}}: one entry
    per distinct dot shape, {dtype, out_dtype, lhs, rhs, out, lhs_batch, rhs_batch, lhs_contracting,
    rhs_contracting, count, flops} (flops of one such dot: 2 x output elements x contracted size). Dots in
    fusion computations (kLoop/kOutput fusions, YNNPACK's `ynn_fusion`, called computations) count once
    per execution of the computation that holds them: a computation's count is the sum over its call sites
    of the caller's count, times the trip count for a while body (`known_trip_count`; without one it
    counts once and `unknown_trip_counts` says how many dots sit in such loops). Each branch of a
    conditional counts once (`conditional_branches` says how many dots sit in branches: an upper bound).
    `custom_calls` lists the custom-call targets, where a library kernel (oneDNN, YNNPACK) could hide a
    matmul that is not an HLO dot and so is not counted.
    Operand shapes come from the module's instructions (HLO names are unique in a module); dots whose
    operands could not be resolved are counted in `unresolved` and left out. Prefer the optimized text: it
    is what runs, and only it carries `known_trip_count` (pre-optimisation loops count once, flagged).
    """
    shapes, comp_dots, callers, entry, current, custom = {}, {}, {}, None, None, {}
    for line in hlo_text.splitlines():
        head = _COMPUTATION.match(line)
        if head and not line.startswith(" ") and "=" not in line.split("(", 1)[0]:
            current = head.group(1)
            comp_dots.setdefault(current, [])
            if line.startswith("ENTRY"):
                entry = current
            continue
        ins = _INSTRUCTION.match(line)
        if ins:
            name, dtype, dims, opcode, rest = ins.groups()
            shapes[name] = (dtype, _dims(dims))
            if opcode == "dot":
                comp_dots.setdefault(current, []).append((dtype, _dims(dims), rest, line))
        if "custom-call(" in line:
            target = re.search(r'custom_call_target="([^"]+)"', line)
            name = target.group(1) if target else "?"
            custom[name] = custom.get(name, 0) + 1
        if current is None or "=" not in line:
            continue
        trip = _TRIP_COUNT.search(line)
        for kind, target in _CALLEE.findall(line):
            for callee in re.findall(r"%?([\w.\-]+)", target):
                factor, flag = 1, None
                if kind in ("body", "condition"):
                    factor, flag = (int(trip.group(1)), None) if trip else (1, "unknown_trip")
                    factor += 1 if kind == "condition" else 0  # the condition runs once more than the body
                elif kind in ("true_computation", "false_computation", "branch_computations"):
                    flag = "branch"
                callers.setdefault(callee, []).append((current, factor, flag))
    memo = {}

    def count(comp, seen=()):
        """(times this computation runs per execution of the entry, set of flags on its call path)."""
        if comp == entry:
            return 1, frozenset()
        if comp in memo:
            return memo[comp]
        if comp in seen:  # a cycle cannot happen in HLO; guard anyway
            return 0, frozenset()
        total, flags = 0, set()
        for caller, factor, flag in callers.get(comp, ()):
            n, f = count(caller, seen + (comp,))
            total += n * factor
            flags |= f | ({flag} if flag else set())
        memo[comp] = (total, frozenset(flags))
        return memo[comp]

    grouped, unresolved, flagged = {}, 0, {"unknown_trip": 0, "branch": 0}
    for comp, dots in comp_dots.items():
        if not dots:
            continue
        n, flags = count(comp) if entry else (1, frozenset())
        for fl in flags:
            flagged[fl] += len(dots)
        for out_dtype, out, rest, line in dots:
            ops = []
            for tok in _split_operands(rest)[:2]:
                m = _OPERAND.match(tok)
                if m and m.group(1) is not None:
                    ops.append((m.group(1), _dims(m.group(2))))
                elif m and m.group(3) in shapes:
                    ops.append(shapes[m.group(3)])
            if len(ops) != 2:
                unresolved += 1
                continue
            (ldt, lhs), (_, rhs) = ops
            spec = {
                "dtype": ldt,
                "out_dtype": out_dtype,
                "lhs": lhs,
                "rhs": rhs,
                "out": out,
                "lhs_batch": _attr_dims(line, "lhs_batch_dims"),
                "rhs_batch": _attr_dims(line, "rhs_batch_dims"),
                "lhs_contracting": _attr_dims(line, "lhs_contracting_dims"),
                "rhs_contracting": _attr_dims(line, "rhs_contracting_dims"),
            }
            key = tuple((k, v) for k, v in spec.items())
            if key not in grouped:
                contracted = math.prod(lhs[d] for d in spec["lhs_contracting"])
                grouped[key] = dict(spec, count=0, flops=2.0 * math.prod(out) * contracted)
            grouped[key]["count"] += n
    dots = sorted((d for d in grouped.values() if d["count"] > 0), key=lambda d: -d["flops"] * d["count"])
    return {
        "dots": dots,
        "unknown_trip_counts": flagged["unknown_trip"],
        "conditional_branches": flagged["branch"],
        "unresolved": unresolved,
        "custom_calls": custom,
    }


_DTYPES = {"f32": jnp.float32, "f64": jnp.float64, "bf16": jnp.bfloat16, "f16": jnp.float16}


def dot_time(spec: dict, repeats: int = 5, target_s: float = 0.02) -> dict:
    """Seconds of one standalone dot of `spec` (an entry of `parse_hlo_dots`), best of `repeats`.

    The dot runs `chain` times in a jitted `fori_loop` (one dispatch, so dispatch does not count); each
    iteration writes one element of the dot's output into its left operand, so the loop carries a true
    dependency (nothing is hoisted) at O(1) extra work. `chain` is sized for about `target_s` per call.
    Returns {seconds, chain, verified}: verified = the compiled chain still holds a dot of these shapes.
    """
    dtype, out_dtype = _DTYPES[spec["dtype"]], _DTYPES[spec["out_dtype"]]
    dn = (
        (tuple(spec["lhs_contracting"]), tuple(spec["rhs_contracting"])),
        (tuple(spec["lhs_batch"]), tuple(spec["rhs_batch"])),
    )
    lhs = jax.random.normal(jax.random.key(0), spec["lhs"], jnp.float32).astype(dtype)
    rhs = (jax.random.normal(jax.random.key(1), spec["rhs"], jnp.float32) / 8).astype(dtype)
    chain = int(np.clip(target_s * 2e10 / max(spec["flops"], 1.0), 8, 2000))  # assumes about 20 GFLOP/s
    corner_in, corner_out = (0,) * len(spec["lhs"]), (0,) * len(spec["out"])

    def run(lhs, rhs):
        def body(i, a):
            out = jax.lax.dot_general(a, rhs, dn, preferred_element_type=out_dtype)
            return a.at[corner_in].set((out[corner_out] * 1e-3).astype(dtype))

        return jax.lax.fori_loop(0, chain, body, lhs)

    compiled = jax.jit(run).lower(lhs, rhs).compile()
    same = [
        d
        for d in parse_hlo_dots(compiled.as_text())["dots"]
        if d["lhs"] == tuple(spec["lhs"]) and d["rhs"] == tuple(spec["rhs"])
    ]
    jax.block_until_ready(compiled(lhs, rhs))
    best = np.inf
    for _ in range(repeats):
        tic = time.perf_counter()
        jax.block_until_ready(compiled(lhs, rhs))
        best = min(best, time.perf_counter() - tic)
    return {"seconds": best / chain, "chain": chain, "verified": bool(same)}


def round_time(tr, rounds: int = 10, repeats: int = 3) -> float:
    """Seconds of one update round alone: `rounds` rounds of one learner update (its fori_loop), initial buffer."""
    runner = tr.init(jax.random.key(0))

    def loop(learners, key):  # `rounds` rounds in the learner's own loop, as one env step with them due
        return tr.learner.update(key, learners, 0, rounds)[0]

    compiled = jax.jit(loop).lower(runner.learners, jax.random.key(1)).compile()
    jax.block_until_ready(compiled(runner.learners, jax.random.key(1)))
    best = np.inf
    for r in range(repeats):
        tic = time.perf_counter()
        jax.block_until_ready(compiled(runner.learners, jax.random.key(2 + r)))
        best = min(best, time.perf_counter() - tic)
    return best / rounds


def update_dot_profile(tr, repeats: int = 5, standalone_rounds: int | None = 10) -> dict:
    """The update round's dots and their ideal time: {dots (each with count and seconds), ideal_s (sum of
    seconds x count), dot_flops (parsed), xla_flops (cost analysis), num_dots, unverified, round_s (one
    round alone, None when standalone_rounds is None), shape_fraction_update_only, parse flags}."""
    _, compiled = compile_update_round(tr)
    parsed = parse_hlo_dots(compiled.as_text())
    for d in parsed["dots"]:
        d.update(dot_time(d, repeats=repeats))
    ideal = sum(d["seconds"] * d["count"] for d in parsed["dots"])
    out = {
        "scenario": tr.config.scenario,
        "batch_size": tr.config.batch_size,
        "dots": [{k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()} for d in parsed["dots"]],
        "num_dots": sum(d["count"] for d in parsed["dots"]),
        "ideal_s": ideal,
        "dot_flops": sum(d["flops"] * d["count"] for d in parsed["dots"]),
        "xla_flops": flops_of(compiled),
        "unverified": sum(not d["verified"] for d in parsed["dots"]),
        **{k: parsed[k] for k in ("unknown_trip_counts", "conditional_branches", "unresolved", "custom_calls")},
    }
    out["round_s"] = round_time(tr, standalone_rounds) if standalone_rounds else None
    out["shape_fraction_update_only"] = ideal / out["round_s"] if out["round_s"] else None
    return out


SHAPE_FRACTION_TARGET = 0.70  # the issue: update FLOP rate >= 70% of its own shapes' matmul rate at width 64


def profile_markdown(profiles: dict) -> list:
    """Markdown lines (a list of str, the first one blank) of the per-scenario dot profiles, the shape fraction's
    ingredients. profiles: {scenario: `update_dot_profile`'s dict, with `hidden` (the layer widths) added}."""
    lines = [
        "",
        "Update round's own dots, each timed alone (jitted chain); ideal = sum of dot time x count. "
        f"Target: shape fraction >= {SHAPE_FRACTION_TARGET:.0%} at width 64.",
        "",
        "| scenario | width | dots/round | distinct shapes | dot GFLOP (XLA GFLOP) | ideal dot ms/round | "
        "round alone ms | shape fraction, update alone |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, p in profiles.items():
        alone = f"{p['round_s'] * 1e3:.2f}" if p.get("round_s") else "-"
        frac = f"{p['shape_fraction_update_only']:.0%}" if p.get("shape_fraction_update_only") else "-"
        flags = [
            f"{p[k]} {k.replace('_', ' ')}"
            for k in ("unverified", "unknown_trip_counts", "conditional_branches", "unresolved")
            if p.get(k)
        ]
        flags += [f"custom calls {p['custom_calls']}"] if p.get("custom_calls") else []
        width = "x".join(map(str, p.get("hidden") or [])) or "-"
        lines.append(
            f"| {name} | {width} | {p['num_dots']} | {len(p['dots'])} | "
            f"{p['dot_flops'] / 1e9:.3f} ({p['xla_flops'] / 1e9:.3f}) | {p['ideal_s'] * 1e3:.2f} | {alone} | "
            f"{frac}{' (' + ', '.join(flags) + ')' if flags else ''} |"
        )
    return lines
