"""The README's instructions work: its Python example runs and tracks, its commands parse.

Cheap on purpose: the Python example runs 1 s instead of 5 s, and every `smc-pin` command the
README shows (code blocks and inline code) is parsed by the real argument parser, so a renamed
subcommand, option or choice fails here. Running the commands is the business of the tests of
each command (test_cli, test_track_cli, test_targets, test_bench).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from smc_pin.cli.main import build_parser
from smc_pin.simulation import SimulationResult, tracking_metrics

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
TEXT = README.read_text(encoding="utf-8")


def _fenced() -> list[tuple[str, str]]:
    """The fenced code blocks of the README as (language, body)."""
    blocks, lang, body = [], None, []
    for line in TEXT.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                blocks.append((lang, "\n".join(body)))
                lang = None
        elif lang is not None:
            body.append(line)
    return blocks


def _commands() -> list[str]:
    """Every `smc-pin ...` command in a fenced block or an inline code span."""
    found = []
    for _lang, block in _fenced():
        for line in block.replace("\\\n", " ").splitlines():  # join continued lines
            for part in line.split("&&"):
                part = part.split("#", 1)[0].strip()
                if part.startswith("smc-pin "):
                    found.append(part)
    outside = re.sub(r"^```.*?^```", "", TEXT, flags=re.S | re.M)
    found += re.findall(r"`(smc-pin [^`]+)`", outside)
    return sorted(set(found))


def _parses(argv: list[str]) -> bool:
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            build_parser().parse_args(argv)
    except SystemExit:
        return False
    return True


def test_readme_python_example_runs_and_tracks(tmp_path, monkeypatch):
    blocks = [body for lang, body in _fenced() if lang == "python"]
    assert len(blocks) == 2, "README has two Python examples, the second continuing the first"
    code = blocks[0]
    assert "duration=5.0" in code
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    exec(compile(code.replace("duration=5.0", "duration=1.0"), "README.md", "exec"), namespace)
    # the MuJoCo example, on the first one's arm, payload and start
    assert ", 5.0, sensor=sensor)" in blocks[1]
    second = blocks[1].replace(", 5.0, sensor=sensor)", ", 1.0, sensor=sensor)")
    exec(compile(second, "README.md", "exec"), namespace)
    mujoco = namespace["result"]
    assert isinstance(mujoco, SimulationResult) and mujoco.info["plant"] == "mujoco"
    mujoco_rms = np.degrees(tracking_metrics(mujoco, 0.5).rms_error).max()
    # measured 0.0221° over t >= 0.5 s under realistic sensing; 1.5x that
    assert mujoco_rms <= 1.5 * 0.0221, mujoco_rms
    result = SimulationResult.load(tmp_path / "ur5.npz")
    assert result.t[-1] == pytest.approx(1.0)
    rms_deg = np.degrees(tracking_metrics(result, 0.5).rms_error)
    # measured 0.0219° worst joint over t >= 0.5 s of this 1 s run (2 kg unknown payload);
    # 1.5x that: a 2x regression of the auto gains fails
    assert np.all(np.isfinite(rms_deg)) and rms_deg.max() <= 1.5 * 0.0219, rms_deg


def test_readme_smc_pin_commands_parse():
    commands = _commands()
    assert {"smc-pin paper", "smc-pin bench --out docs", "smc-pin robots"} <= set(commands)
    assert any(c.startswith("smc-pin track --robot panda --space cartesian") for c in commands)
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for command in commands:
        argv = shlex.split(command)[1:]
        if len(argv) == 1:  # a mention of the subcommand (`smc-pin track`: ...)
            assert argv[0] in sub.choices, f"README names no such subcommand: {command}"
        else:
            assert _parses(argv), f"README command does not parse: {command}"


def test_command_check_rejects_a_bad_command():
    assert not _parses(["paper", "--no-such-option"])
    assert not _parses(["track", "--robot", "panda", "--space", "orbit"])
    assert not _parses(["no-such-command"])


def test_readme_paper_options_exist_with_their_choices():
    para = re.search(r"\nOptions: (.*?)\n\n", TEXT, flags=re.S)
    assert para, "README lists the options of smc-pin paper"
    options = re.findall(r"`(--[\w-]+)(?: ([^`]+))?`", para.group(1))
    assert len(options) >= 8
    for flag, value in options:
        if "|" in value:
            for choice in value.split("|"):
                assert _parses(["paper", flag, choice]), f"smc-pin paper {flag} {choice}"
            assert not _parses(["paper", flag, "no_such_choice"]), f"{flag} lists no choices"
        elif value:
            assert _parses(["paper", flag, "1"]), f"smc-pin paper {flag} {value}"
        else:  # a switch, or an option whose value the README leaves out
            assert _parses(["paper", flag]) or _parses(["paper", flag, "x"]), flag


def test_readme_install_and_other_commands_exist():
    pyproject = (REPO / "pyproject.toml").read_text()  # no tomllib on Python 3.10
    section = pyproject.split("[project.optional-dependencies]", 1)[1].split("\n[", 1)[0]
    extras = re.findall(r"^(\w+) = \[", section, flags=re.M)
    assert {"test", "dev"} <= set(extras)
    for extra in re.findall(r'pip install -e "\.\[(\w+)\]"', TEXT):
        assert extra in extras, extra
    for script in re.findall(r"python (examples/\w+\.py)", TEXT):
        assert (REPO / script).is_file(), script
    assert "bash .ci/run" in TEXT and (REPO / ".ci" / "run").is_file()
    for link in re.findall(r"\]\(((?:docs|examples)/[^)#]+)\)", TEXT):
        assert (REPO / link).exists(), link
