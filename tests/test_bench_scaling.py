"""bench.scaling_bench's command line: bad options are refused before minutes of measuring."""

from __future__ import annotations

import pytest

from bench import scaling_bench


def test_bad_repeats_or_baseline_tree_are_refused_in_one_line(monkeypatch, capsys, tmp_path):
    def measured(*args, **kwargs) -> None:
        raise AssertionError("a measurement started")

    monkeypatch.setattr(scaling_bench, "end_to_end", measured)
    for argv, message in ((["--repeats", "0"], "--repeats must be at least 1"),
                          (["--baseline-tree", str(tmp_path)], "not a tether source tree")):
        with pytest.raises(SystemExit) as stop:
            scaling_bench.main(argv)
        assert stop.value.code == 2
        assert message in capsys.readouterr().err.strip().splitlines()[-1]
