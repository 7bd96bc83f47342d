"""Episode seeds: one pure function of (run seed, stream, episode index).

Training, validation and test episodes draw from disjoint streams: the stream sits in the top
bits of the 63-bit seed, so no test layout is ever seen in training or model selection. Test
seeds ignore the run seed, so every model of a study is tested on the same 500 worlds.
"""

from __future__ import annotations

import numpy as np

STREAMS = {"train": 0, "validation": 1, "test": 2}
_STREAM_SHIFT = 60
_TEST_ROOT = 20221023  # fixed root shared by every run: the date of IROS 2022, for recognisability


def episode_seed(stream: str, run_seed: int, index: int) -> int:
    """Seed of episode ``index`` (0-based) of ``stream``; in [0, 2**63)."""
    if stream not in STREAMS:
        raise ValueError(f"unknown seed stream {stream!r} (allowed: {', '.join(STREAMS)})")
    root = _TEST_ROOT if stream == "test" else run_seed
    words = np.random.SeedSequence([root, STREAMS[stream], index]).generate_state(2, np.uint32)
    low = (int(words[0]) << 28) ^ int(words[1])
    return (STREAMS[stream] << _STREAM_SHIFT) | (low & ((1 << _STREAM_SHIFT) - 1))
