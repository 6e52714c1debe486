"""Host-side run logging: per-seed JSONL metrics, TensorBoard scalars, a progress bar and a learning-curve plot.

Nothing here is jitted or imported by jitted code. The trainer reduces metrics in-graph to a few values per seed and
hands them over between jitted chunks as numpy arrays with a leading seed axis.

On-disk layout of a run directory::

    run_dir/metrics/seed_<k>.jsonl   one JSON object per `log` call: {"episode", "sps", <metric>: value, ...}
    run_dir/tb/seed_<k>/             TensorBoard event files (tensorboardX), scalars at step = episode
    run_dir/learning_curve.png       written by `close` (or `plot`): mean over seeds with a min-max band

`k` is the seed value itself, not its index. Non-finite values are stored as JSON `null` so the files stay strict JSON.
Appends are flushed after every call, so a crash loses at most the row being written; a torn last line is skipped by
`read_metrics`. Resuming truncates each file to episodes <= E by rewriting it atomically (`jaxmarl_pe.atomic`),
and tells TensorBoard to purge events from step E+1 on, so neither sink shows duplicates.

tensorboardX, tqdm's bar and matplotlib are imported lazily, where used.
"""

from __future__ import annotations

import json
import logging
import math
import pathlib
import re

import numpy as np

from jaxmarl_pe.atomic import savefig_atomic, write_text_atomic

_LOG = logging.getLogger(__name__)
_RESERVED = ("episode", "sps")
_REWARD_PREFIX = "episode/reward/"
_SEED_FILE = re.compile(r"^seed_(-?\d+)\.jsonl$")


def _natural(text: str) -> list:
    """Sort key that orders agent_2 before agent_10."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text)]


def _json_value(value):
    """A Python scalar from `ndarray.tolist()` as a strict-JSON value; non-finite floats become None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _read_rows(path: pathlib.Path) -> list[dict]:
    """All rows of one JSONL file; a torn final line (crash mid-append) is dropped, any other bad line raises."""
    lines = path.read_text(encoding="utf-8").split("\n")
    rows = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as err:
            # Only the last line can be torn: every complete row ends in "\n", so it is followed by a (maybe empty)
            # line.
            if number == len(lines):
                _LOG.warning("%s: ignoring a torn last line (%d characters)", path, len(line))
                continue
            raise ValueError(f"{path}: line {number} is not valid JSON ({err.msg})") from err
    return rows


def read_metrics(run_dir) -> dict[int, list[dict]]:
    """Read back the JSONL metrics of a run.

    Args:
      run_dir: the run directory given to `RunLogger` (holds `metrics/seed_<k>.jsonl`).

    Returns:
      {seed: rows}, seeds ascending; rows in file order, each {"episode": int, "sps": float | None, name: value | None}.
    """
    metrics_dir = pathlib.Path(run_dir) / "metrics"
    if not metrics_dir.is_dir():
        raise ValueError(
            f"run_dir={str(run_dir)!r} has no metrics/ folder; expected {metrics_dir} from a RunLogger run"
        )
    found = {}
    for path in metrics_dir.iterdir():
        match = _SEED_FILE.match(path.name)
        if match:
            found[int(match.group(1))] = _read_rows(path)
    return dict(sorted(found.items()))


def learning_curves(metrics: dict[int, list[dict]], key_prefix: str = _REWARD_PREFIX) -> dict[str, dict]:
    """Aggregate each metric that starts with `key_prefix` over seeds, episode by episode.

    Seeds need not log the same episodes; at each episode only the seeds with a finite value count.

    Args:
      metrics: {seed: rows} as returned by `read_metrics`.
      key_prefix: which metric names to take, e.g. "episode/reward/".

    Returns:
      {name: {"episode", "mean", "low", "high", "count"}}, each a float array [num_episodes] (count: int) over the
      sorted union of episodes; low/high are the min/max over seeds; mean/low/high are NaN where count is 0.
      Names are ordered teams first (no digits in the suffix), then agents and vector entries in natural order.
    """
    names = {name for rows in metrics.values() for row in rows for name in row if name.startswith(key_prefix)}
    names.difference_update(_RESERVED)  # only matters for key_prefix=""
    ordered = sorted(names, key=lambda n: (bool(re.search(r"\d", n[len(key_prefix) :])), _natural(n)))
    curves = {}
    for name in ordered:
        per_seed = [{row["episode"]: row.get(name) for row in rows if name in row} for rows in metrics.values()]
        episodes = np.array(sorted({e for values in per_seed for e in values}), dtype=np.int64)
        table = np.full((len(per_seed), len(episodes)), np.nan)  # [num_seeds, num_episodes]
        column = {int(e): i for i, e in enumerate(episodes)}
        for s, values in enumerate(per_seed):
            for episode, value in values.items():
                if value is not None:
                    table[s, column[episode]] = float(value)
        finite = np.isfinite(table)
        count = finite.sum(axis=0)
        seen = count > 0
        # Explicit masking instead of nanmean/nanmin: those warn on all-NaN columns, and warnings are errors in tests.
        mean = np.full(len(episodes), np.nan)
        low = np.full(len(episodes), np.nan)
        high = np.full(len(episodes), np.nan)
        mean[seen] = np.where(finite, table, 0.0).sum(axis=0)[seen] / count[seen]
        low[seen] = np.where(finite, table, np.inf).min(axis=0)[seen]
        high[seen] = np.where(finite, table, -np.inf).max(axis=0)[seen]
        curves[name] = {"episode": episodes.astype(float), "mean": mean, "low": low, "high": high, "count": count}
    return curves


class RunLogger:
    """Writes what a training run leaves behind: per-seed JSONL, TensorBoard scalars, a progress bar, a plot.

    Use as a context manager or call `close()`; `close` also writes `learning_curve.png`.

    Attributes:
      nonfinite: {metric name: number of non-finite per-seed values seen so far}; each name is reported once through
        the `logging` module when it first turns non-finite, and a summary is logged at `close`.
    """

    def __init__(
        self,
        run_dir,
        num_seeds: int,
        seeds: list[int],
        total_episodes: int,
        tensorboard: bool = True,
        progress: bool = True,
        resume_from_episode: int | None = None,
    ):
        """Open the sinks of a run.

        Args:
          run_dir: directory of the run; created if missing.
          num_seeds: length of the leading axis of every metric array.
          seeds: the seed values, in the order of that axis (they name the files).
          total_episodes: episodes per seed the run will reach (the progress bar's total).
          tensorboard: also write TensorBoard event files under run_dir/tb/seed_<k>/.
          progress: show a tqdm bar on stderr; False for headless runs.
          resume_from_episode: continue an earlier run from episode E: each JSONL keeps only rows with episode <= E and
            TensorBoard purges events after E. None starts a new run, which refuses a run_dir that already has rows.
        """
        if not _is_int(num_seeds) or num_seeds < 1:
            raise ValueError(f"num_seeds={num_seeds!r} is invalid; expected a positive int")
        seeds = list(seeds)
        if len(seeds) != num_seeds or not all(_is_int(s) for s in seeds) or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds={seeds!r} is invalid; expected {num_seeds} distinct ints (num_seeds={num_seeds})")
        if not _is_int(total_episodes) or total_episodes < 1:
            raise ValueError(f"total_episodes={total_episodes!r} is invalid; expected a positive int")
        if resume_from_episode is not None and (not _is_int(resume_from_episode) or resume_from_episode < 0):
            raise ValueError(f"resume_from_episode={resume_from_episode!r} is invalid; expected None or an int >= 0")
        self.run_dir = pathlib.Path(run_dir)
        self.num_seeds = int(num_seeds)
        self.seeds = [int(s) for s in seeds]
        self.total_episodes = int(total_episodes)
        self.nonfinite: dict[str, int] = {}
        self._closed = False

        metrics_dir = self.run_dir / "metrics"
        metrics_dir.mkdir(parents=True, exist_ok=True)
        paths = [metrics_dir / f"seed_{seed}.jsonl" for seed in self.seeds]
        self._last_episode = -1
        if resume_from_episode is None:
            used = [str(p) for p in paths if p.exists() and p.stat().st_size > 0]
            if used:
                raise ValueError(
                    f"run_dir={str(self.run_dir)!r} already holds metrics ({', '.join(used)}); pass "
                    "resume_from_episode=E to continue that run, or choose a new run_dir"
                )
        else:
            kept_last = [self._truncate(p, int(resume_from_episode)) for p in paths]
            self._last_episode = max(kept_last)
        self._files = [open(p, "a", encoding="utf-8") for p in paths]

        self._writers = []
        if tensorboard:
            from tensorboardX import SummaryWriter

            purge = None if resume_from_episode is None else int(resume_from_episode) + 1
            # The JSONL files are the record; event files are a view, so a 10 s flush interval is enough.
            self._writers = [
                SummaryWriter(
                    logdir=str(self.run_dir / "tb" / f"seed_{seed}"), purge_step=purge, max_queue=1024, flush_secs=10
                )
                for seed in self.seeds
            ]

        self._bar = None
        if progress:
            from tqdm import tqdm

            start = 0 if resume_from_episode is None else min(int(resume_from_episode), self.total_episodes)
            self._bar = tqdm(
                total=self.total_episodes, initial=start, unit="ep", dynamic_ncols=True, desc=self.run_dir.name
            )

    @staticmethod
    def _truncate(path: pathlib.Path, episode: int) -> int:
        """Keep rows with row["episode"] <= episode; returns the last kept episode (-1 if none)."""
        rows = _read_rows(path) if path.exists() else []
        kept = [row for row in rows if row["episode"] <= episode]
        write_text_atomic(path, "".join(json.dumps(row, allow_nan=False) + "\n" for row in kept))
        return max((row["episode"] for row in kept), default=-1)

    def _expand(self, metrics: dict) -> list[tuple[str, list]]:
        """[(name, per-seed values)], with [num_seeds, k] arrays split into name/0 .. name/k-1."""
        columns = []
        for name, value in metrics.items():
            if not isinstance(name, str) or name in _RESERVED:
                raise ValueError(f"metric name {name!r} is invalid; expected a str other than {list(_RESERVED)}")
            array = np.asarray(value)
            if array.ndim not in (1, 2) or array.shape[0] != self.num_seeds:
                raise ValueError(
                    f"metric {name!r} has shape {array.shape}; expected ({self.num_seeds},) or "
                    f"({self.num_seeds}, k) with the seed axis first"
                )
            if not (
                np.issubdtype(array.dtype, np.floating)
                or np.issubdtype(array.dtype, np.integer)
                or array.dtype == np.bool_
            ):
                raise ValueError(f"metric {name!r} has dtype {array.dtype}; expected a real float, int or bool dtype")
            if array.ndim == 1:
                columns.append((name, array.tolist()))
            else:
                columns.extend((f"{name}/{j}", array[:, j].tolist()) for j in range(array.shape[1]))
        names = [name for name, _ in columns]
        if len(set(names)) != len(names):
            clashes = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"metric names {clashes} occur twice (a vector metric's name/<j> equals another metric)")
        return columns

    def _report_nonfinite(self, episode: int, name: str, values: list) -> None:
        bad = [seed for seed, v in zip(self.seeds, values) if isinstance(v, float) and not math.isfinite(v)]
        if not bad:
            return
        if name not in self.nonfinite:
            _LOG.warning("episode %d: %s is non-finite for seeds %s (written as null)", episode, name, bad)
        self.nonfinite[name] = self.nonfinite.get(name, 0) + len(bad)

    def log(self, episode: int, metrics: dict[str, np.ndarray], sps: float) -> None:
        """Record one set of metrics for every seed.

        Args:
          episode: episodes completed per seed so far; strictly increasing across calls.
          metrics: {name: array [num_seeds] or [num_seeds, k]}; a vector is written as name/0 .. name/k-1.
          sps: environment steps per second since the last call (all seeds together), for the bar and the rows.
        """
        if self._closed:
            raise RuntimeError("RunLogger.log called after close()")
        if not _is_int(episode) or episode <= self._last_episode:
            raise ValueError(
                f"episode={episode!r} is invalid; expected an int > {self._last_episode} (the last one "
                "logged): episodes must increase"
            )
        episode = int(episode)
        sps = float(sps)
        columns = self._expand(metrics)
        for name, values in columns:
            self._report_nonfinite(episode, name, values)
        self._report_nonfinite(episode, "sps", [sps] * self.num_seeds)

        for s, f in enumerate(self._files):
            row = {"episode": episode, "sps": _json_value(sps)}
            row.update((name, _json_value(values[s])) for name, values in columns)
            f.write(json.dumps(row, allow_nan=False) + "\n")
            f.flush()
        if self._writers:
            from tensorboardX.proto.summary_pb2 import Summary

            # One event per seed holding every scalar: add_scalar queues one event per value through a
            # multiprocessing queue, which is 6-10x slower. Non-finite values go in as they are; TensorBoard shows them.
            for s, writer in enumerate(self._writers):
                values = [Summary.Value(tag=name, simple_value=float(v[s])) for name, v in columns]
                values.append(Summary.Value(tag="sps", simple_value=sps))
                writer.file_writer.add_summary(Summary(value=values), global_step=episode)
        self._last_episode = episode
        if self._bar is not None:
            self._update_bar(episode, columns, sps)

    def _update_bar(self, episode: int, columns: list[tuple[str, list]], sps: float) -> None:
        parts = []
        for name, values in columns:
            team = name[len(_REWARD_PREFIX) :]
            # Teams only (good, adversary, ...): per-agent and vector entries would crowd the line.
            if not name.startswith(_REWARD_PREFIX) or "/" in team or re.fullmatch(r"agent_\d+", team):
                continue
            finite = [float(v) for v in values if math.isfinite(v)]
            parts.append(f"{team}={sum(finite) / len(finite):.3g}" if finite else f"{team}=nan")
        parts.append(f"sps={self._bar.format_sizeof(sps)}" if math.isfinite(sps) else f"sps={sps}")
        if self.nonfinite:
            parts.append(f"nonfinite={sum(self.nonfinite.values())}")
        self._bar.set_postfix_str(" ".join(parts), refresh=False)
        # The bar counts episodes; tqdm derives rate and ETA from these increments.
        self._bar.update(max(0, min(episode, self.total_episodes) - self._bar.n))

    def close(self) -> None:
        """Flush and close every sink, then write run_dir/learning_curve.png. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        for f in self._files:
            f.close()
        for writer in self._writers:
            writer.close()
        if self._bar is not None:
            self._bar.close()
        if self.nonfinite:
            _LOG.warning("run %s: non-finite values written as null: %s", self.run_dir, self.nonfinite)
        self.plot()

    def __enter__(self) -> "RunLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def plot(self, path=None, key_prefix: str = _REWARD_PREFIX) -> pathlib.Path:
        """`plot_metrics` of this run (its files flushed first); default path run_dir/learning_curve.png."""
        for f in self._files:
            if not f.closed:
                f.flush()
        return plot_metrics(self.run_dir, self.seeds, path, key_prefix)


def plot_metrics(run_dir, seeds, path=None, key_prefix: str = _REWARD_PREFIX) -> pathlib.Path:
    """Plot every metric of a run starting with `key_prefix` (read back from its JSONL files), one panel each.

    Each panel shows the mean over `seeds` against the episode with a shaded min-max band over seeds.

    Args:
      run_dir: the run directory (its metrics/ folder is read, nothing else is touched).
      seeds: the training seeds to plot.
      path: where to write the PNG; default run_dir/learning_curve.png.
      key_prefix: which metrics to plot, e.g. "episode/reward/" (teams and agents) or "eval/".

    Returns:
      The path of the PNG, written atomically.
    """
    # Figure + the Agg canvas directly: no pyplot global state, no GUI backend, nothing to leak between calls.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    run_dir = pathlib.Path(run_dir)
    path = run_dir / "learning_curve.png" if path is None else pathlib.Path(path)
    metrics = read_metrics(run_dir)
    metrics = {seed: metrics.get(seed, []) for seed in seeds}
    curves = learning_curves(metrics, key_prefix)
    num_cols = max(1, min(3, len(curves)))
    num_rows = max(1, math.ceil(len(curves) / num_cols))
    fig = Figure(figsize=(4.5 * num_cols, 3.2 * num_rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(num_rows, num_cols, squeeze=False).ravel()
    for ax in axes[len(curves) :]:
        ax.set_axis_off()
    if not curves:
        axes[0].text(0.5, 0.5, f"no metrics named {key_prefix}* yet", ha="center", va="center")
    for ax, (name, curve) in zip(axes, curves.items()):
        ax.plot(curve["episode"], curve["mean"], color="C0", label=f"mean over {len(seeds)} seeds")
        ax.fill_between(
            curve["episode"],
            curve["low"],
            curve["high"],
            color="C0",
            alpha=0.25,
            linewidth=0,
            label="min-max over seeds",
        )
        ax.set_title(name[len(key_prefix) :] or name)
        ax.set_xlabel("episode")
        ax.set_ylabel(key_prefix.strip("/"))
        ax.grid(alpha=0.3)
    if curves:
        axes[0].legend(loc="best", fontsize="small")
    fig.suptitle(run_dir.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    return savefig_atomic(fig, path, dpi=100)  # the temporary name keeps path's suffix: the format as before
