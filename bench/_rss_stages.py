"""Peak resident memory of a build per stage: RSS sampled every 2 ms in a thread.

At each new high the sampler notes the main thread's innermost frames in
``isohypse``; the report gives, per stage (the function ``build()`` was in)
and per innermost line, the highest RSS seen there. Used by
``bench/bench_jobres.py --cases nodes --stages``.
"""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

_PAGE = os.sysconf("SC_PAGE_SIZE")


def rss() -> int:
    """Resident bytes of this process now."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * _PAGE


def _where(frame: Any) -> tuple[str, str]:
    """(stage, innermost line) of a main-thread frame: the call below build() and the last isohypse line."""
    ours = [s for s in traceback.extract_stack(frame) if f"{os.sep}isohypse{os.sep}" in s.filename]
    stage, inner = "?", "?"
    for i, s in enumerate(ours):
        if s.name == "build" and s.filename.endswith("build.py") and i + 1 < len(ours):
            nxt = ours[i + 1]
            stage = f"{Path(nxt.filename).stem}.{nxt.name}"
    if ours:
        inner = f"{Path(ours[-1].filename).name}:{ours[-1].lineno} {ours[-1].name}"
    return stage, inner


def profiled_build(src: str, out: str, base: int) -> None:
    """Build ``src`` with one worker and print the peak per stage in bytes per node over ``base``."""
    from isohypse.build import build

    main_id = threading.get_ident()
    peaks: dict[tuple[str, str], int] = {}
    high = [0]
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            r = rss()
            if r > high[0] - (1 << 20):  # near or past the high: note where
                high[0] = max(high[0], r)
                frame = sys._current_frames().get(main_id)
                if frame is not None:
                    key = _where(frame)
                    peaks[key] = max(peaks.get(key, 0), r)
            time.sleep(0.002)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    summary = build(src, out, workers=1)
    done.set()
    th.join()
    n = summary.vertices
    by_stage: dict[str, tuple[int, str]] = {}
    for (stage, inner), r in peaks.items():
        if r > by_stage.get(stage, (0, ""))[0]:
            by_stage[stage] = (r, inner)
    print(f"  peak per stage, B/node over the baseline ({n:,} nodes):")
    for stage, (r, inner) in sorted(by_stage.items(), key=lambda kv: -kv[1][0]):
        print(f"  {(r - base) / n:7.0f}  {stage:<28} highest at {inner}")
