"""The README's quoted outputs are what the code prints (so they cannot drift).

The README marks each quoted output with an HTML comment naming the command, e.g.
``<!-- output: steady -->`` before a fenced block. This test runs the same command in-process and
compares the block line by line, with the figures that depend on the machine (timings) masked.
To refresh the blocks after an intended change: ``python tests/test_readme.py --update``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SCREENING = str(Path(__file__).resolve().parents[1] / "studies" / "cases" / "screening.toml")  # what make run runs
COMMANDS = {
    "steady": ["steady", "--span-over-chord", "4", "--alpha-deg", "5", "--out", "{out}/steady"],
    "run": ["run", SCREENING, "--out", "{out}/default", "--quiet"],
    # tbem-wake commands (diagnostics.cli) on the default run, which they run first
    "wake_rings": ["wake", "rings", "{out}/default"],
    "wake_balance": ["wake", "balance", "{out}/default"],
}


def _main(args):
    """tbem's CLI, or tbem-wake's for ["wake", ...] (after the default run they read)."""
    from tbem.cli import main

    if args[0] != "wake":
        return main(args)
    from diagnostics.cli import main as wake_main

    folder = Path(args[-1])
    if not (folder / "wake.nc").is_file():
        assert main(["run", SCREENING, "--out", str(folder), "--quiet"]) == 0
    return wake_main(args[1:])
BLOCK = re.compile(r"<!-- output: (\w+) -->\n```\n(.*?)```", re.S)
TIMING = re.compile(r"\d+(\.\d+)? s(/step)?\b")


def printed(name: str, out_dir: Path, capsys) -> str:
    """What ``tbem <command>`` prints to stdout, with the output folder shown as ``runs``."""
    args = [a.format(out=out_dir) for a in COMMANDS[name]]
    if args[0] == "wake":
        _main(["run", SCREENING, "--out", str(out_dir / "default"), "--quiet"])
        capsys.readouterr()
    assert _main(args) == 0
    return capsys.readouterr().out.replace(str(out_dir), "runs")


def masked(text: str) -> list[str]:
    return [TIMING.sub("<t> s", line).rstrip() for line in text.strip().splitlines()]


def blocks() -> dict[str, str]:
    return {m.group(1): m.group(2) for m in BLOCK.finditer(README.read_text())}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_readme_output_is_what_the_command_prints(name, tmp_path, capsys):
    quoted = blocks()
    assert name in quoted, f"README.md has no '<!-- output: {name} -->' block"
    assert masked(printed(name, tmp_path, capsys)) == masked(quoted[name]), \
        "README output drifted: run `python tests/test_readme.py --update`"


if __name__ == "__main__" and "--update" in sys.argv:
    import contextlib
    import io
    import tempfile

    import tbem

    tbem.init()
    text = README.read_text()
    with tempfile.TemporaryDirectory() as tmp:
        for name in COMMANDS:
            buffer = io.StringIO()
            args = [a.format(out=tmp) for a in COMMANDS[name]]
            if args[0] == "wake" and not (Path(tmp) / "default" / "wake.nc").is_file():
                with contextlib.redirect_stdout(io.StringIO()):
                    _main(["run", "--out", f"{tmp}/default", "--quiet"])
            with contextlib.redirect_stdout(buffer):
                assert _main(args) == 0
            new = buffer.getvalue().replace(tmp, "runs")
            text = re.sub(rf"(<!-- output: {name} -->\n```\n)(.*?)(```)", lambda m: m.group(1) + new + m.group(3),
                          text, flags=re.S)
    README.write_text(text)
    print("README.md blocks updated:", ", ".join(COMMANDS))
