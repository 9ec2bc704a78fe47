"""``python -m bench.run --quick``: every benchmark runs at tiny sizes and its section is written."""

from __future__ import annotations

import re
from pathlib import Path

from bench.report import Section, write_sections
from bench.run import main


def test_quick_run_writes_every_section(tmp_path: Path) -> None:
    out = tmp_path / "BENCHMARKS.md"
    out.write_text("# Benchmarks\n\nhand-written notes stay\n\n<!-- bench:other -->\nkept\n<!-- /bench:other -->\n")
    assert main(["--quick", "--only", "hotel", "crowd", "scaling", "loader", "train", "evaluate", "--out", str(out)]) == 0
    text = out.read_text()
    assert "hand-written notes stay" in text and "<!-- bench:other -->\nkept" in text
    for name in ("hotel", "crowd", "scaling", "loader", "train", "evaluate"):
        assert text.count(f"<!-- bench:{name} -->") == 1
    assert "Command: `python -m bench.run --quick" in text and "nproc" in text and "load average" in text
    hotel = re.search(r"<!-- bench:hotel -->(.*?)<!-- /bench:hotel -->", text, re.S).group(1)
    for mode in ("bare TinyRenderer, naive world", "naive factory", "optimised factory"):
        row = next(line for line in hotel.splitlines() if line.startswith(f"| {mode} |"))
        frames, per_core = row.split("|")[2:4]
        assert int(frames) > 0 and float(per_core) > 0
    assert "| workers=2 |" in text
    for metric in ("loader windows/s", "training samples/s", "evaluator steps/s per core, orca"):
        row = next(line for line in text.splitlines() if line.startswith(f"| {metric} |"))
        assert float(row.split("|")[2]) > 0


def test_sections_are_replaced_in_place(tmp_path: Path) -> None:
    out = tmp_path / "B.md"
    write_sections(out, [Section("a", "A", ("first body",)), Section("b", "B", ("second body",))])
    write_sections(out, [Section("a", "A", ("third body",))])
    text = out.read_text()
    assert "third body" in text and "first body" not in text and "second body" in text
    assert text.index("bench:a") < text.index("bench:b")


def test_quick_synthetic_simulation_reports_both_scenes_and_the_quality_bar(tmp_path: Path) -> None:
    out = tmp_path / "BENCHMARKS.md"
    assert main(["--quick", "--only", "synthetic", "--out", str(out)]) == 0
    section = re.search(r"<!-- bench:synthetic -->(.*?)<!-- /bench:synthetic -->", out.read_text(), re.S).group(1)
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in section.splitlines()
            if line.startswith("| ") and not line.startswith("| scene")}  # fmt: skip
    assert set(rows) == {"eth", "hotel", "total"}
    assert int(rows["total"][0]) == 40 and float(rows["total"][4]) > 0  # trajectories, CPU s
    assert "Quality bar" in section and "met." in section
