"""Every command and snippet of the README and the user guide runs as written, so the docs cannot drift.

The pages are read as a user reads them: each fenced block is found in the Markdown, and a
``<!-- docs-test: ... -->`` comment just before it says how it is checked when that is not obvious:

- ``bash`` blocks: every command runs in a scratch folder that holds the checkout's ``maps``,
  ``examples``, ``tests`` and ``planner`` folders (so the paths read as from a source checkout);
  ``trailer-planner`` runs in this process (``planner.cli.main.main``). A command is expected to
  exit 0 unless its line ends in a comment ``# exit N``. Lines ``NAME=value`` set shell variables
  for the commands after them.
- ``python`` blocks run as scripts in such a folder; ``prints TEXT`` asks that their output hold TEXT.
- ``json``/``yaml`` blocks are data: ``write FILE`` saves the block as FILE, and ``run COMMAND``
  then runs a command (as in a bash block) that must accept it; or a later block of the page says
  ``uses FILE`` and runs with that file in its folder.
- ``text`` blocks (synopses, trees) are not run; ``skip REASON`` exempts any other block and must say why.
- ``slow`` marks a block that runs long: it then runs only with ``-m slow``.

A block of a runnable language with neither a way to run it nor ``skip`` fails the test, so a new
snippet is checked from the day it is written.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES = [p for p in PAGES if "_build" not in p.parts]
LINKED = ("maps", "examples", "tests", "planner")
NOT_RUN = {"text", ""}
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
FENCE = re.compile(r"^```(\{[\w-]+\}|\w*)\s*$")  # a language, or a MyST directive such as {toctree}
MARKER = re.compile(r"^<!--\s*docs-test:\s*(.*?)\s*-->\s*$")


@dataclass(frozen=True)
class Block:
    """One fenced block of a page, with the ``docs-test`` directive written before it (may be empty)."""

    page: Path
    line: int
    language: str
    text: str
    directive: str

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks_of(page: Path) -> list[Block]:
    lines = page.read_text(encoding="utf-8").splitlines()
    found, i, directive = [], 0, ""
    while i < len(lines):
        marker = MARKER.match(lines[i])
        if marker:
            directive = marker.group(1)
        fence = FENCE.match(lines[i])
        if fence:
            start = i
            i += 1
            body = []
            while not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            found.append(Block(page, start + 1, fence.group(1), "\n".join(body) + "\n", directive))
            directive = ""
        elif lines[i].strip() and not marker:
            directive = ""  # a directive applies to the block right after it only
        i += 1
    return found


ALL_BLOCKS = [b for page in PAGES for b in blocks_of(page)]


def commands_of(script: str) -> list[tuple[str, int]]:
    """Logical command lines of a shell snippet (continuations joined) with the exit code each expects."""
    joined = re.sub(r"\\\n\s*", " ", script)
    commands = []
    for line in joined.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        expected = re.search(r"#\s*exit (\d+)", line)
        commands.append((line, int(expected.group(1)) if expected else 0))
    return commands


def scratch(tmp_path: Path) -> Path:
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def run_shell(commands: list[tuple[str, int]], cwd: Path, where: str) -> None:
    """Run a snippet's commands in ``cwd``: ``trailer-planner`` in this process (one import of the
    package for all of them, as cheap as the tests of the CLI), anything else through bash."""
    variables: dict[str, str] = {}
    for command, expected in commands:
        assignment = re.match(r"^(\w+)=(\S*)(\s+#.*)?$", command)
        if assignment:
            variables[assignment.group(1)] = assignment.group(2)
            continue
        words = shlex.split(command, comments=True)
        words = [re.sub(r"\$(\w+)", lambda m: variables[m.group(1)], w) for w in words]
        if words[0] == "trailer-planner":
            code, output = run_cli(words[1:], cwd)
        else:
            proc = subprocess.run(words, cwd=cwd, env=ENV, capture_output=True, text=True, timeout=900)
            code, output = proc.returncode, proc.stdout[-3000:] + "\n" + proc.stderr[-3000:]
        assert code == expected, f"{where}: `{command}` exited {code}, the docs say {expected}\n{output}"


def run_cli(argv: list[str], cwd: Path) -> tuple[int, str]:
    """``trailer-planner ARGV`` in ``cwd``, in this process: its exit code and what it printed."""
    import contextlib
    import io

    from planner.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    before = Path.cwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse's --help and usage errors
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(before)
    return code, out.getvalue()[-3000:] + "\n" + err.getvalue()[-3000:]


def data_files(block: Block) -> dict[str, str]:
    """The files a block ``uses``: the text of the data blocks of its page that ``write`` them."""
    files = {}
    for name in re.findall(r"\buses ([^\s;]+)", block.directive):
        sources = [b for b in ALL_BLOCKS if b.page == block.page and re.search(rf"\bwrite {re.escape(name)}\b",
                                                                                 b.directive)]
        assert sources, f"{block.name}: no block of the page writes {name}"
        files[name] = sources[-1].text
    return files


def _param(block: Block):
    marks = [pytest.mark.slow] if re.search(r"\bslow\b", block.directive) else []
    return pytest.param(block, id=block.name, marks=marks)


RUNNABLE = [b for b in ALL_BLOCKS
            if b.language not in NOT_RUN and not b.language.startswith("{") and not b.directive.startswith("skip")]


@pytest.mark.parametrize("block", [_param(b) for b in RUNNABLE])
def test_snippet_runs_as_written(block: Block, tmp_path):
    cwd = scratch(tmp_path)
    for name, text in data_files(block).items():
        (cwd / name).write_text(text)
    if block.language in ("bash", "sh", "console"):
        run_shell(commands_of(block.text), cwd, block.name)
    elif block.language == "python":
        script = cwd / "snippet.py"
        script.write_text(block.text)
        proc = subprocess.run([sys.executable, str(script)], cwd=cwd, env=ENV, capture_output=True, text=True,
                              timeout=900)
        assert proc.returncode == 0, f"{block.name}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        printed = re.search(r"\bprints (.*?)(?:;|$)", block.directive)
        assert printed is None or printed.group(1) in proc.stdout, f"{block.name}: printed\n{proc.stdout}"
    else:
        written = re.search(r"\bwrite ([^\s;]+)", block.directive)
        command = re.search(r"\brun (.*?)(?:;|$)", block.directive)
        assert written, f"{block.name}: a {block.language} block needs `write FILE` and `run COMMAND` or a user"
        if command is None:
            users = [b for b in ALL_BLOCKS if b.page == block.page and f"uses {written.group(1)}" in b.directive]
            assert users, f"{block.name}: nothing runs {written.group(1)} (`run COMMAND`, or `uses` in a later block)"
            return
        (cwd / written.group(1)).write_text(block.text)
        run_shell(commands_of(command.group(1)), cwd, block.name)


def test_every_block_is_checked_or_says_why():
    skipped = [b for b in ALL_BLOCKS if b.directive.startswith("skip")]
    assert all(len(b.directive.split()) > 1 for b in skipped), [b.name for b in skipped if b.directive == "skip"]
    assert all(b.language in NOT_RUN or b.language.startswith("{")
               or b.language in ("bash", "sh", "console", "python", "json", "yaml") for b in ALL_BLOCKS), \
        {b.language for b in ALL_BLOCKS}
    # the pages hold snippets at all (a parser that finds none would pass everything)
    assert len(RUNNABLE) >= 10


def test_readme_set_up_commands_are_what_ci_runs():
    """The README's two set-up commands stay first, and .ci/run runs both: the first verbatim in a fresh
    temporary copy of the checkout (so the demo writes nothing into it), the second's install and tests."""
    first = next(b for b in ALL_BLOCKS if b.page.name == "README.md")
    assert first.directive.startswith("skip"), "the set-up block is run by .ci/run, not here"
    install, tests = first.text.strip().splitlines()
    assert install == "python3 -m venv .venv && .venv/bin/pip install '.[viz]' && .venv/bin/trailer-planner demo"
    assert tests == ("python3 -m venv .venv && .venv/bin/pip install '.[test]' && "
                     ".venv/bin/python -m pytest -q -p no:cacheprovider")
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3 -m venv .venv" in ci
    assert ".venv/bin/pip install -q '.[test]' && .venv/bin/python -m pytest -q -p no:cacheprovider" in ci
    # the first command, joined as the script writes it over two lines, inside a subshell in the copy
    code = [line.split("#")[0].strip() for line in ci.splitlines() if not line.lstrip().startswith("#")]
    joined = " ".join(code)
    assert install in joined, "the README's first command is not in .ci/run"
    demo = joined[:joined.index(install)]
    assert demo.rstrip().endswith('(cd "$demo_dir/src" && export TMPDIR="$demo_dir/tmp" &&'), demo[-200:]
    assert 'demo_dir="$(mktemp -d' in joined and "trap 'rm -rf \"$demo_dir\"' EXIT" in joined
    assert "failed\" >&2 exit 1" in joined[joined.index(install):]  # loudly, with a non-zero exit
    assert joined.index(install) < joined.index("-m pytest")  # the tests' summary stays the run's last


def test_api_reference_lists_every_public_name():
    import planner

    listed = set(re.findall(r"^   (\w+)$", (ROOT / "docs" / "reference" / "api.rst").read_text(), re.M))
    assert listed == set(planner.__all__) - {"errors"}


def test_swept_path_example_writes_nothing_into_the_working_directory(tmp_path):
    """Run without a folder, the example puts its pictures in a new folder it names, not where it is run;
    given a folder (run from the checkout), it writes them there and says what each analysis found."""
    cwd = tmp_path / "here"
    cwd.mkdir()
    given = tmp_path / "given"
    given.mkdir()
    # the two runs are independent: side by side, not one after another
    procs = [subprocess.Popen([sys.executable, str(ROOT / "examples" / "swept_path_api.py"), *folder], cwd=where,
                              env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for folder, where in (((), cwd), ((str(given),), ROOT))]
    (out, err), (given_out, given_err) = (proc.communicate(timeout=600) for proc in procs)
    proc, given_proc = procs
    assert proc.returncode == 0, out + err
    assert list(cwd.iterdir()) == []
    folder = Path(out.splitlines()[-1].removeprefix("pictures in "))
    try:
        assert sorted(p.name for p in folder.iterdir()) == ["follow.png", "template.png", "turn_test.png"]
    finally:
        for picture in folder.iterdir():
            picture.unlink()
        folder.rmdir()
    assert given_proc.returncode == 0, given_out + given_err
    lines = given_out.splitlines()
    assert lines[0].startswith("turn test: pass") and lines[2].startswith("follow: followed")
    assert all((given / f).stat().st_size > 10_000 for f in ("turn_test.png", "template.png", "follow.png"))


def test_command_line_synopsis_names_only_options_the_commands_have():
    """The synopsis on the command-line page is text, not run: each option it lists must be one its command takes."""
    import argparse

    from planner.cli.main import _build_parser

    parser = _build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    page = ROOT / "docs" / "guide" / "command-line.md"
    synopsis = next(b for b in blocks_of(page) if b.language == "text")
    listed: dict[str, set[str]] = {}
    command = None
    for line in synopsis.text.splitlines():
        head = re.match(r"^trailer-planner (\S+)", line)
        if head:
            command = head.group(1)
            listed.setdefault(command, set())
        if command is None or line.lstrip().startswith("#"):
            continue
        listed[command] |= set(re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", line.split(" # ")[0]))
    assert set(listed) - {"--version"} <= set(sub.choices), set(listed) - set(sub.choices)
    unknown = {name: sorted(options - set(sub.choices[name]._option_string_actions))
               for name, options in listed.items() if name in sub.choices}
    assert not any(unknown.values()), unknown
    assert len(listed) >= 10
