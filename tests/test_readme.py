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


NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
#: How far a quoted figure may lie from the printed one, by the line it is on. The runs round
#: differently on different CPUs (Taichi compiles with fast math, so the vectorised sums differ in
#: their last bits) and the rolled-up wake amplifies that: between two of this project's machines the
#: screening run's mean pressure thrust moved by 1e-5 relative, the rings' figures by up to 0.4%, the
#: wake energy rate by 0.2%, and the old rows' impulse drift (a chaotic figure, docs/method.md §10.4),
#: hence the strict impulse route, by 75% and 2.3%. Those are masked; the rest of the wake commands'
#: figures must agree to 1%, every word and the layout must be the same, and the steady and run
#: blocks (whose printed digits the round-off does not reach) must be the same to the digit.
CHAOTIC = ("  momentum:", "            of which")
RELATIVE = 0.01


def same_output(printed_lines: list[str], quoted_lines: list[str], relative: float = RELATIVE) -> list[str]:
    """The line pairs that differ beyond what the machine's round-off explains (see RELATIVE)."""
    if relative == 0.0:
        return [f"printed {a!r}, quoted {b!r}" for a, b in zip(printed_lines, quoted_lines) if a != b] + (
            [] if len(printed_lines) == len(quoted_lines) else [f"{len(printed_lines)} lines printed, "
                                                                f"{len(quoted_lines)} quoted"])
    if len(printed_lines) != len(quoted_lines):
        return [f"{len(printed_lines)} lines printed, {len(quoted_lines)} quoted"]
    bad = []
    for a, b in zip(printed_lines, quoted_lines):
        if NUMBER.sub("#", a) != NUMBER.sub("#", b):
            bad.append(f"printed {a!r}, quoted {b!r}")
            continue
        if b.startswith(CHAOTIC):
            continue
        for x, y in zip(NUMBER.findall(a), NUMBER.findall(b)):
            if abs(float(x) - float(y)) > relative * max(abs(float(x)), abs(float(y))) + 10.0 ** -_decimals(y):
                bad.append(f"printed {a!r}, quoted {b!r}")
                break
    return bad


def _decimals(number: str) -> int:
    """The quoted figure's last digit, as a power of ten (its rounding is allowed on top)."""
    mantissa = number.lower().split("e")[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def blocks() -> dict[str, str]:
    return {m.group(1): m.group(2) for m in BLOCK.finditer(README.read_text())}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_readme_output_is_what_the_command_prints(name, tmp_path, capsys):
    quoted = blocks()
    assert name in quoted, f"README.md has no '<!-- output: {name} -->' block"
    bad = same_output(masked(printed(name, tmp_path, capsys)), masked(quoted[name]),
                      RELATIVE if name.startswith("wake_") else 0.0)
    assert not bad, "README output drifted: run `python tests/test_readme.py --update`:\n" + "\n".join(bad)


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
