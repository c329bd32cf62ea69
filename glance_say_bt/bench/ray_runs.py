"""Play a benchmark's independent runs on Ray (``bench tasks --ray [ADDRESS]``): a local Ray
with one CPU per core by default, or the cluster at an address, with a progress bar.

Why a module of its own: the process pool of :func:`glance_say_bt.harness.results.run_parallel`
serves one machine; Ray spreads the same runs over a cluster. Ray (the ``ray`` install
extra, as for ``bench intent --sweep``: :mod:`glance_say_bt.bench.intent_sweep`) is
imported only here, only when asked for, and its absence is a clear error naming the extra.
Results come back in the order of the work, whatever order Ray finishes them in, so a table
does not depend on the scheduling.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

T = TypeVar("T")
R = TypeVar("R")

RAY_EXTRA = "ray"
RAY_REQUIREMENT = "ray>=2.9"
LOCAL = "local"  # the address that means: start a Ray on this machine


class RayMissingError(ValueError):
    """Ray is not installed: the message names the extra to install (exit 2 at the CLI)."""


def import_ray(what: str = "bench tasks --ray") -> Any:
    try:
        import ray
    except ModuleNotFoundError:
        raise RayMissingError(
            f"{what} runs on Ray, which is not installed: install the '{RAY_EXTRA}' extra "
            f"(pip install 'glance-say-bt[{RAY_EXTRA}]', i.e. {RAY_REQUIREMENT}), or leave "
            "out --ray to run on this machine's process pool"
        ) from None
    return ray


def run_on_ray(fn: Callable[[T], R], work: Sequence[T], address: str | None = LOCAL, *,
               console: Console | None = None, label: str = "runs",
               ray: Any = None) -> list[R]:
    """``[fn(w) for w in work]`` as Ray tasks (one CPU each), in the order of ``work``.

    ``address``: ``"local"`` or ``None`` starts a Ray on this machine with one CPU per
    core; anything else is the address of a running cluster (``ray.init(address=...)``).
    A Ray this process already started is used as it is, and left running. ``ray``: the
    module (tests pass a stand-in; default: imported, :class:`RayMissingError` without it).
    """
    ray = ray if ray is not None else import_ray()
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "configure_logging": False}
        if address and address != LOCAL:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=os.cpu_count() or 1, **kwargs)
    try:
        task = ray.remote(num_cpus=1)(fn)
        index = {task.remote(w): k for k, w in enumerate(work)}
        results: list[Any] = [None] * len(work)
        pending = list(index)
        with Progress(TextColumn(f"[bold]{label}[/] on Ray"), BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn(),
                      console=console or Console(), transient=True) as progress:
            bar = progress.add_task(label, total=len(work))
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    results[index[ref]] = ray.get(ref)
                    progress.advance(bar)
        return results
    finally:
        if started:
            ray.shutdown()
