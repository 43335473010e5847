"""One runner for all episode work: a list of jobs in, their results out, in job order.

A :class:`Job` is a module-level function with its keyword arguments and the seed it is
reported by: one episode (``bimanual-gym evaluate``, study 003's trials), a shard of episodes
(``bimanual-gym collect``: :mod:`bimanual_gym.demos.collect`) or one repetition of a study.
:func:`run` executes them

* in process, one after the other (``workers=1``, the default: Ray is not needed);
* on the local cores (``workers=N``: a Ray instance of N CPUs started here, stopped after);
* on a cluster (``ray_address="ADDR"``, or ``"auto"``: the Ray cluster this machine belongs
  to; every node needs the same bimanual_gym installed).

Ray (``pip install 'bimanual_gym[ray]'``) is imported only for the last two. A Ray instance
already running in this process (``ray.init`` by the caller, e.g. a test) is used as it is and
left running.

Determinism: a job is self-contained (it builds its env and seeds it from its own seed), so its
result does not depend on which worker runs it or on what ran before; :func:`run` returns the
results in the order of ``jobs`` whatever the order they finished in. Hence 1, 2 or N workers
give the same results (``tests/test_runner.py`` checks it bit for bit).

Faults:

* a worker that dies mid-job (killed, out of memory, a lost node) makes Ray run the job again on
  another worker, up to ``max_retries`` times; a job that still cannot finish is a failure
  ``"worker died: ..."``. A job that writes files must therefore start from a clean slate and
  publish its output atomically (the collect shards do: staging folder, then rename);
* a job that raises is a failure with its seed and traceback; the other jobs go on.

Progress and results: one bar over all jobs (episodes done, failures, rate); ``partial``, a JSON
Lines file, gets one line per job as it finishes (its index, seed, label, the error or the
value); :func:`summary_table` is the table printed at the end.
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimanual_gym._extras import progress_bar, require

EXTRA = "ray"


@dataclass(frozen=True)
class Job:
    """``fn(**kwargs)``; ``fn`` must be importable by name on the workers (a module-level
    function of an installed module), ``kwargs`` picklable. ``weight``: the episodes it holds
    (what the progress bar counts)."""

    fn: Callable[..., Any]
    kwargs: Mapping[str, Any]
    seed: int
    label: str = ""
    weight: int = 1

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise TypeError(f"Job.fn must be callable, got {type(self.fn).__name__}")
        if self.weight < 1:
            raise ValueError(f"Job.weight must be >= 1, got {self.weight}")


@dataclass(frozen=True)
class JobResult:
    """What became of ``jobs[index]``: ``value`` (what ``fn`` returned) or ``error``."""

    index: int
    seed: int
    label: str
    value: Any = None
    error: str | None = None
    seconds: float = 0.0
    worker: str = ""  # host:pid of the process that ran it to the end

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class RunnerConfig:
    """Where jobs run (module docstring): ``workers`` local CPUs, unless ``ray_address`` names a
    cluster (then its CPUs). ``max_retries``: re-runs of a job whose worker died;
    ``partial``: a JSON Lines file of results as they arrive (none: no file); ``window``: jobs
    in flight per CPU of the Ray cluster (bounds the driver's memory for long lists)."""

    workers: int = 1
    ray_address: str | None = None
    max_retries: int = 3
    progress: bool = True
    desc: str = "episodes"
    partial: Path | None = None
    window: int = 4
    ray_init: Mapping[str, Any] = field(default_factory=dict)  # more ray.init keyword arguments

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window}")

    @property
    def uses_ray(self) -> bool:
        return self.workers > 1 or self.ray_address is not None


def _execute(
    fn: Callable[..., Any], kwargs: Mapping[str, Any]
) -> tuple[Any, str | None, float, str]:
    """Run one job where it lands: (value, error, seconds, host:pid); an exception is caught
    and returned as its traceback so that Ray does not retry it (it would raise again)."""
    start = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        value = fn(**kwargs)
    except Exception:  # the job's failure is a result; KeyboardInterrupt etc. stop the run
        return None, traceback.format_exc(), time.perf_counter() - start, worker
    return value, None, time.perf_counter() - start, worker


def run(
    jobs: Sequence[Job],
    config: RunnerConfig | None = None,
    on_result: Callable[[JobResult], None] | None = None,
) -> list[JobResult]:
    """Every job once (module docstring); results in the order of ``jobs``. ``on_result`` is
    called in this process with each result as it arrives (in the order they finish)."""
    config = config or RunnerConfig()
    jobs = list(jobs)
    results: list[JobResult | None] = [None] * len(jobs)
    bar = _Progress(sum(j.weight for j in jobs), config)
    partial = None
    if config.partial is not None:
        config.partial.parent.mkdir(parents=True, exist_ok=True)
        partial = config.partial.open("a")
    try:
        stream = _run_ray(jobs, config) if config.uses_ray else _run_here(jobs)
        for result in stream:
            results[result.index] = result
            bar.update(jobs[result.index].weight, result.ok)
            if partial is not None:
                partial.write(json.dumps(_partial_row(result), default=_jsonable) + "\n")
                partial.flush()
            if on_result is not None:
                on_result(result)
    finally:
        bar.close()
        if partial is not None:
            partial.close()
    return [r for r in results if r is not None]


def _run_here(jobs: Sequence[Job]) -> Iterator[JobResult]:
    for i, job in enumerate(jobs):
        value, error, seconds, worker = _execute(job.fn, job.kwargs)
        yield JobResult(i, job.seed, job.label, value, error, seconds, worker)


def _run_ray(jobs: Sequence[Job], config: RunnerConfig) -> Iterator[JobResult]:
    ray = require("ray", EXTRA)
    started = not ray.is_initialized()
    if started:
        init: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
            **config.ray_init,
        }
        if config.ray_address is None:
            init["num_cpus"] = config.workers
        else:
            init["address"] = config.ray_address
        ray.init(**init)
    remote = ray.remote(num_cpus=1, max_retries=config.max_retries, retry_exceptions=False)(
        _execute
    )
    in_flight_max = max(1, int(ray.cluster_resources().get("CPU", 1))) * config.window
    pending: dict[Any, int] = {}
    todo = iter(enumerate(jobs))
    try:
        while True:
            while len(pending) < in_flight_max:
                nxt = next(todo, None)
                if nxt is None:
                    break
                i, job = nxt
                pending[remote.remote(job.fn, job.kwargs)] = i
            if not pending:
                break
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                job = jobs[i]
                try:
                    value, error, seconds, worker = ray.get(ref)
                except ray.exceptions.RayError as exc:  # its worker died max_retries + 1 times
                    value, error, seconds, worker = None, f"worker died: {exc}", 0.0, ""
                yield JobResult(i, job.seed, job.label, value, error, seconds, worker)
    finally:
        for ref in pending:  # an interrupt: drop what has not finished
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


class _Progress:
    """The one bar over all jobs: episodes done, failures, rate (tqdm's); plain lines on
    stderr without tqdm."""

    def __init__(self, total: int, config: RunnerConfig) -> None:
        self.total, self.done, self.failures = total, 0, 0
        self.enabled, self.desc = config.progress, config.desc
        self.bar = progress_bar(total, config.desc, "ep", config.progress)
        self.start = time.perf_counter()

    def update(self, n: int, ok: bool) -> None:
        self.done += n
        self.failures += not ok
        if self.bar is not None:
            self.bar.update(n)
            self.bar.set_postfix(failed=self.failures)
        elif self.enabled:
            rate = self.done / max(time.perf_counter() - self.start, 1e-9)
            print(
                f"{self.desc}: {self.done}/{self.total}, {self.failures} failed, {rate:.2f} ep/s",
                file=sys.stderr,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _partial_row(result: JobResult) -> dict[str, Any]:
    row = {
        "index": result.index,
        "seed": result.seed,
        "label": result.label,
        "ok": result.ok,
        "seconds": round(result.seconds, 4),
        "worker": result.worker,
    }
    return row | ({"value": result.value} if result.ok else {"error": result.error})


def _jsonable(value: Any) -> Any:
    """``json.dumps`` default: dataclasses as dicts, numpy values as lists / numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return repr(value)


def read_partial(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a ``partial`` file (a torn last line, from a crash, is skipped)."""
    rows = []
    for line in Path(path).read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def failures(results: Sequence[JobResult]) -> list[JobResult]:
    return [r for r in results if not r.ok]


def summary_table(results: Sequence[JobResult], wall_s: float | None = None) -> str:
    """Jobs, failures, time per job and rate; then one line per failure with its seed and the
    last line of its error."""
    n, bad = len(results), failures(results)
    seconds = [r.seconds for r in results if r.ok]
    workers = len({r.worker for r in results if r.worker})
    rows = [
        ("jobs", str(n)),
        ("succeeded", str(n - len(bad))),
        ("failed", str(len(bad))),
        ("workers seen", str(workers)),
        ("s per job", f"{np.mean(seconds):.2f} (max {max(seconds):.2f})" if seconds else "-"),
    ]
    if wall_s is not None:
        rows += [("wall time", f"{wall_s:.1f} s"), ("jobs per s", f"{n / max(wall_s, 1e-9):.2f}")]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    for r in bad:
        last = (r.error or "").strip().splitlines()[-1:] or ["?"]
        lines.append(f"failed: job {r.index} {r.label} seed {r.seed}: {last[0]}")
    return "\n".join(lines)


def add_arguments(parser) -> None:
    """``--workers`` and ``--ray-address`` for a command that runs episodes."""
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="1: run the episodes in this process; N: on N local cores through Ray ([ray] extra)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        help="run on this Ray cluster (ADDR:PORT, ray://..., or auto); none: see --workers",
    )


def config_from_args(args, desc: str, partial: Path | None = None) -> RunnerConfig:
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    return RunnerConfig(
        workers=args.workers, ray_address=args.ray_address, desc=desc, partial=partial
    )
