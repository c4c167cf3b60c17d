"""docs/extending.md, run: every ```python block runs, every ```toml block parses, every
``armbench ...`` line of a ```sh block runs, and every file the page shows is the file of
the example package (tests/plugin_pkg) it names, word for word.

A file block is one whose first line is ``# file: PATH``: it is written to PATH in a
temporary folder (the current folder of everything run here, and on ``PYTHONPATH``), and a
Python file is run by importing it as its module. Any other Python block is a script run
there, after every file is written; the command lines run there too, as
``python -m armbench.cli ...``."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import armbench

SRC = Path(armbench.__file__).resolve().parents[1]
ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "extending.md"
PKG = ROOT / "tests" / "plugin_pkg"
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)
SHOWN = [
    "pyproject.toml",
    "armbench_example_plugin/sliding_mode.py",
    "armbench_example_plugin/disturbance.py",
    "armbench_example_plugin/pendulum.py",
    "armbench_example_plugin/study.py",
    "sliding-mode.toml",
]


def _blocks() -> list[tuple[str, str | None, str]]:
    """(language, file path or None, text) of every fenced block, in order."""
    out = []
    for m in BLOCK.finditer(DOC.read_text()):
        lang, text = m.group(1), m.group(2)
        first, _, rest = text.partition("\n")
        f = re.fullmatch(r"# file: (\S+)", first)
        out.append((lang, f.group(1), rest) if f else (lang, None, text))
    return out


def test_the_page_shows_the_example_package_file_by_file():
    files = {path: text for _, path, text in _blocks() if path is not None}
    assert list(files) == SHOWN
    for path, text in files.items():
        assert text == (PKG / path).read_text(), f"docs/extending.md differs from {path}"


def test_every_toml_block_parses():
    tomls = [text for lang, _, text in _blocks() if lang == "toml"]
    assert len(tomls) >= 4
    for text in tomls:
        tomllib.loads(text)


def _run(args: list[str], cwd: Path) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), str(cwd)])}
    out = subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=600, env=env, cwd=cwd
    )
    assert out.returncode == 0, f"{args}:\n{out.stdout}\n{out.stderr}"
    return out.stdout


def test_every_python_block_and_command_line_runs(tmp_path):
    blocks = _blocks()
    modules = []
    for lang, path, text in blocks:
        if path is not None:
            (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / path).write_text(text)
            if lang == "python":
                modules.append(path.removesuffix(".py").replace("/", "."))
    assert len(modules) == 4
    # the files: imported as their modules, which registers what each defines
    said = _run(
        ["-c", "import importlib, sys\n"
         "for m in sys.argv[1:]:\n    importlib.import_module(m)\n"
         "import armbench as ab\n"
         "print(ab.control.get('sliding-mode').__name__, ab.robots.load('pendulum').n,"
         " ab.events.get('torque_sine').__name__, 'sliding-vs-pd' in ab.studies.names())",
         *modules],
        tmp_path,
    )  # fmt: skip
    assert said.split() == ["SlidingMode", "1", "TorqueSine", "True"]
    scripts = [text for lang, path, text in blocks if lang == "python" and path is None]
    assert scripts, "the page checks the compiled path with a script"
    for i, text in enumerate(scripts):
        (tmp_path / f"block_{i}.py").write_text(text)
        out = _run([f"block_{i}.py"], tmp_path)
        print(out, end="")
    lines = [
        line
        for lang, _, text in blocks
        if lang == "sh"
        for line in text.splitlines()
        if line.startswith("armbench ")
    ]
    assert any(" run " in f" {x} " for x in lines) and any(" mc " in f" {x} " for x in lines)
    for line in lines:
        _run(["-m", "armbench.cli", *shlex.split(line)[1:]], tmp_path)


@pytest.mark.parametrize("lang", ["python", "toml", "sh"])
def test_the_page_has_blocks_of_each_kind_it_promises(lang):
    assert any(b[0] == lang for b in _blocks())
