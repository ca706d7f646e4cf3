"""``progress=True``: a tqdm bar per stage of a long call."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def tqdm_progress() -> Callable[[int, int, str], None]:
    """A ``progress(done, total, stage)`` that draws one tqdm bar per stage."""
    try:
        from tqdm import tqdm
    except ImportError as e:
        raise ImportError(
            "progress=True draws a tqdm bar, and tqdm is not installed: pip install tqdm "
            "(or pass a callable progress(done, total, stage))"
        ) from e
    state: dict[str, Any] = {"bar": None, "stage": None}

    def report(done: int, total: int, stage: str) -> None:
        bar = state["bar"]
        if bar is None or state["stage"] != stage:
            if bar is not None:
                bar.close()
            bar = tqdm(total=total, desc=stage, unit="frame")
            state["bar"], state["stage"] = bar, stage
        bar.update(done - bar.n)
        if done >= total:
            bar.close()
            state["bar"] = None

    return report
