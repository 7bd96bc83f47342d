"""bench.all's command line: anything but --quick is refused before the hours of measuring."""

from __future__ import annotations

import pytest

from bench import all as bench_all


def test_an_unknown_option_or_help_starts_no_benchmark(monkeypatch, capsys):
    def measured() -> None:
        raise AssertionError("a benchmark started")

    monkeypatch.setattr(bench_all, "every_bench", measured)
    monkeypatch.setattr(bench_all, "quick_figures", measured)
    for argv, code in ((["--quik"], 2), (["--help"], 0)):
        with pytest.raises(SystemExit) as stop:
            bench_all.main(argv)
        assert stop.value.code == code
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("unrecognized arguments: --quik")
