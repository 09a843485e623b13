"""`make demo`'s outputs: a short list at the end, and an interrupted or failed demo leaves the
outputs of the last complete one untouched (no log, summary and plots of two runs)."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.launch import demo


class FakeCli:
    """Stands for `pursuit up` and `pursuit plot`: writes the files they would write, tagged
    with the run; `fail_at` ends that command with a status, or a Ctrl-C."""

    def __init__(self, tag: str, fail_at: str | None = None, interrupt: bool = False) -> None:
        self.tag = tag
        self.fail_at = fail_at
        self.interrupt = interrupt

    def __call__(self, argv: list[str]) -> int:
        command = argv[0]
        if command == "up":
            Path(argv[argv.index("--record") + 1]).write_text(self.tag)
            Path(argv[argv.index("--summary") + 1]).write_text(self.tag)
        if command == self.fail_at:
            if self.interrupt:
                raise KeyboardInterrupt
            return 1
        if command == "plot":
            out = Path(argv[argv.index("-o") + 1])
            out.write_text(self.tag)
            out.with_name(f"{out.stem}-ranges.png").write_text(self.tag)
        return 0


def run(monkeypatch: pytest.MonkeyPatch, out: Path, fake: FakeCli) -> int:
    monkeypatch.setattr(demo.cli, "main", fake)
    return demo.main(["--out", str(out)])


def contents(out: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in out.iterdir()}


def test_the_demo_lists_every_output(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(monkeypatch, tmp_path, FakeCli("first")) == 0
    assert contents(tmp_path) == {
        "swarm-chase.mcap": "first",
        "swarm-chase-summary.json": "first",
        "swarm-chase.png": "first",
        "swarm-chase-ranges.png": "first",
    }
    tail = capsys.readouterr().out.split("demo: wrote\n", 1)[1].splitlines()
    assert len(tail) == 5
    for line, what in zip(tail, ("log", "summary", "trajectories", "ranges"), strict=False):
        assert line.split() == [str(demo.outputs(tmp_path, "swarm-chase")[what]), what]


@pytest.mark.parametrize("interrupt", [False, True])
@pytest.mark.parametrize("fail_at", ["up", "plot"])
def test_a_failed_or_interrupted_demo_leaves_the_last_complete_outputs(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, fail_at: str, interrupt: bool
) -> None:
    assert run(monkeypatch, tmp_path, FakeCli("first")) == 0
    before = contents(tmp_path)
    fake = FakeCli("second", fail_at=fail_at, interrupt=interrupt)
    if interrupt:
        with pytest.raises(KeyboardInterrupt):
            run(monkeypatch, tmp_path, fake)
    else:
        assert run(monkeypatch, tmp_path, fake) == 1
    assert contents(tmp_path) == before  # nothing of the second run, no leftover folder
