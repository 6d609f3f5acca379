"""The README's Python examples run as written, and print what they say they print.

A statement followed by ``# → VALUE`` is evaluated and its ``repr`` compared with VALUE
(the text after the arrow up to two spaces or the end of the line).
"""

import ast
import re

from .conftest import ROOT


def _expected(line):
    m = re.search(r"#\s*→\s*(.+?)(?:\s{2,}|$)", line)
    return m.group(1).strip() if m else None


def test_readme_python_examples_run_and_print_what_they_say(monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "README has no python example"
    monkeypatch.chdir(ROOT)
    checked = 0
    for block in blocks:
        lines = block.splitlines()
        namespace = {}
        for node in ast.parse(block).body:
            code = compile(ast.Module([node], []), "README.md", "exec")
            want = _expected(lines[node.end_lineno - 1])
            if want is None:
                exec(code, namespace)
                continue
            assert isinstance(node, ast.Expr), f"README line {node.lineno}: only an expression can show a value"
            got = eval(compile(ast.Expression(node.value), "README.md", "eval"), namespace)
            assert repr(got) == want, f"README line {node.lineno}: prints {got!r}, the README says {want}"
            checked += 1
    assert checked >= 6
