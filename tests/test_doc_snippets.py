"""Every Python block of README.md and docs/ runs, so the docs cannot drift from the code.

The blocks of one file run in order in one namespace (a later block may use
a name an earlier one made, as a reader would), in a scratch folder holding
a copy of ``examples/``, with matplotlib on its non-interactive backend.
Fenced ``python`` blocks and MyST-NB ``{code-cell}`` cells are both run; a
block whose first line is ``# not run: <reason>`` is shown to readers but
skipped here (the reason must say why, e.g. it needs a compiler).
"""

import os
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>```+|~~~+)\s*(?P<info>[^\n]*)$")
PYTHON_INFOS = {"python", "py", "python3", "pycon"}
SKIP_MARK = "# not run:"


def documentation_files():
    """README.md and the Markdown pages of docs/ (not the generated build or API stubs)."""
    files = [ROOT / "README.md"]
    docs = ROOT / "docs"
    for path in sorted(docs.rglob("*.md")):
        rel = path.relative_to(docs).parts
        if rel[0] in {"_build", "api", "_templates"} or ".ipynb_checkpoints" in rel:
            continue
        files.append(path)
    return files


def _is_python(info):
    info = info.strip()
    if info.startswith("{code-cell}"):
        rest = info[len("{code-cell}"):].strip()
        return rest in {"", "ipython3", "python3", "python"}
    return info.split()[0] in PYTHON_INFOS if info else False


def python_blocks(text):
    """``(line, code)`` of every Python block of a Markdown text (line: its first line of code).

    Examples
    --------
    >>> python_blocks("a\\n```python\\nx = 1\\n```\\n```bash\\nls\\n```\\n")
    [(3, 'x = 1\\n')]
    """
    blocks = []
    lines = text.splitlines(keepends=True)
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i].rstrip("\n"))
        if not m:
            i += 1
            continue
        fence, info, start = m.group("fence"), m.group("info"), i + 1
        body = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i][len(m.group("indent")):] if lines[i].startswith(m.group("indent")) else lines[i])
            i += 1
        i += 1
        if _is_python(info):
            # MyST cell options (":tags: [...]" lines, or a "---" front block)
            while body and re.match(r"^:[\w-]+:", body[0]):
                body.pop(0)
            if body and body[0].strip() == "---":
                end = next((k for k in range(1, len(body)) if body[k].strip() == "---"), None)
                if end is not None:
                    body = body[end + 1:]
            blocks.append((start + 1, "".join(body)))
    return blocks


def _run_doctest(code, namespace, where):
    """Run a ``>>>`` block as a doctest in *namespace*; a mismatch raises AssertionError."""
    import doctest

    flags = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS
    test = doctest.DocTestParser().get_doctest(code, namespace, where, where, 0)
    report = []
    runner = doctest.DocTestRunner(optionflags=flags)
    runner.run(test, out=report.append, clear_globs=False)
    if runner.failures:
        raise AssertionError("".join(report))


def _label(path):
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("path", documentation_files(), ids=_label)
def test_documentation_blocks_run(path, tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks = python_blocks(path.read_text(encoding="utf-8"))
    if not blocks:
        pytest.skip(f"{_label(path)} has no Python block")
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    if (ROOT / "docs" / "images").is_dir():
        (tmp_path / "docs").mkdir()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("BONDGRAPH_INVERSION_ROOT", str(tmp_path))
    namespace = {"__name__": "__doc_snippet__"}
    for line, code in blocks:
        if code.lstrip().startswith(SKIP_MARK):
            reason = code.lstrip()[len(SKIP_MARK):].splitlines()[0].strip()
            assert reason, f"{_label(path)}:{line}: a skipped block must say why"
            continue
        try:
            if code.lstrip().startswith(">>>"):
                _run_doctest(code, namespace, f"{_label(path)}:{line}")
            else:
                exec(compile(code, f"{_label(path)}:{line}", "exec"), namespace)
        except Exception as exc:  # report the block, not this test's frame
            raise AssertionError(f"{_label(path)}, block at line {line} failed: {type(exc).__name__}: {exc}") from exc
        finally:
            plt.close("all")


def test_blocks_are_found_in_every_kind_of_fence():
    text = "```python\na = 1\n```\n\n```{code-cell} ipython3\n:tags: [hide-input]\nb = 2\n```\n\n```\nnot python\n```\n"
    assert [code for _, code in python_blocks(text)] == ["a = 1\n", "b = 2\n"]


def test_readme_has_blocks():
    assert len(python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))) >= 2
