"""Reading YAML with positions: every problem found later points at FILE:LINE:COL.

ruamel.yaml's round-trip loader keeps each node's line and column; the helpers here
parse a document (with clear errors for broken YAML, bad tagged values and absurd
nesting) and find the position of a field path such as ``threats[2].power``.
"""

from __future__ import annotations

import re
from pathlib import Path

from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError

from ..errors import ScenarioError, ScenarioIssue

__all__ = ["parse_yaml", "read_text", "position", "key_position", "path_str", "parse_path", "MAX_DEPTH"]


def path_str(loc):
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out



def parse_path(path):
    loc = []
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        loc.append(int(index) if index else name)
    return tuple(loc)



def position(doc, loc):
    """1-based (line, column) of the YAML node at ``loc`` (deepest existing node)."""
    node, pos = doc, (0, 0)
    for part in loc:
        lc = getattr(node, "lc", None)
        try:
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    break
                pos = (lc.item(part) if lc is not None else None) or pos
            else:
                if not isinstance(node, dict) or part not in node:
                    break
                pos = (lc.value(part) if lc is not None else None) or pos
            node = node[part]
        except (KeyError, IndexError, TypeError, AttributeError):
            break
    return pos[0] + 1, pos[1] + 1



def key_position(doc, loc):
    """Position of the *key* ``loc[-1]`` (for unknown keys), else of the node."""
    if loc and not isinstance(loc[-1], int):
        parent = doc
        for part in loc[:-1]:
            try:
                parent = parent[part]
            except (KeyError, IndexError, TypeError):
                return position(doc, loc)
        lc = getattr(parent, "lc", None)
        if lc is not None and isinstance(parent, dict) and loc[-1] in parent:
            line, col = lc.key(loc[-1])
            return line + 1, col + 1
    return position(doc, loc)



def _yaml():
    yaml = YAML(typ="rt")
    yaml.allow_duplicate_keys = False
    return yaml



def parse_yaml(text, source):
    """YAML text → a ruamel round-trip document (keeps positions).

    Raises
    ------
    ScenarioError
        For invalid YAML (with its line and column) or an empty document.
    """
    try:
        doc = _yaml().load(text)
    except RecursionError:
        raise ScenarioError([ScenarioIssue("", f"invalid YAML: nested deeper than the parser can follow "
                                               f"(at most {MAX_DEPTH} levels are meaningful)", source, 1, 1)]) from None
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark is not None else (None, None)
        problem = exc.problem or str(exc).splitlines()[0]
        if exc.context and "duplicate" in str(exc.problem or ""):
            problem = f"{problem} ({exc.context})"
        raise ScenarioError([ScenarioIssue("", f"invalid YAML: {problem}", source, line, col)]) from None
    except YAMLError as exc:
        raise ScenarioError([ScenarioIssue("", f"invalid YAML: {exc}", source)]) from None
    except (ValueError, TypeError, ArithmeticError) as exc:  # a tagged value its constructor refuses
        line, col, what = _bad_tagged_value(text)
        raise ScenarioError([ScenarioIssue("", f"invalid YAML value{what}: {exc}", source, line, col)]) from None
    if doc is None:
        raise ScenarioError([ScenarioIssue("", "the file is empty", source, 1, 1)])
    deep = _too_deep(doc)
    if deep is not None:
        line, col = deep
        raise ScenarioError([ScenarioIssue("", f"nested deeper than {MAX_DEPTH} levels: no scenario or study field "
                                               "is", source, line, col)])
    return doc



def _bad_tagged_value(text):
    """(line, column, description) of the first explicitly tagged scalar that fails to load.

    The document is composed (nodes with positions, nothing constructed) and each
    scalar whose explicit tag differs from what its text resolves to on its own (say
    ``!!int 2.5``) is constructed alone; the first that fails is the culprit.
    """
    yaml = _yaml()
    try:
        root = yaml.compose(text)
    except (YAMLError, RecursionError):
        return None, None, ""
    stack = [root] if root is not None else []
    while stack:
        node = stack.pop(0)
        value = node.value
        if isinstance(value, list):
            stack[:0] = [c for item in value for c in (item if isinstance(item, tuple) else (item,))]
            continue
        implicit = yaml.resolver.resolve(type(node), value, (True, False))
        if node.tag == implicit:
            continue
        try:
            yaml.constructor.construct_object(node, deep=True)
        except Exception:  # noqa: BLE001 - any failure of this node's constructor locates the error
            mark = node.start_mark
            return mark.line + 1, mark.column + 1, f" {value!r} tagged {node.tag.split(':')[-1]}"
    return None, None, ""



MAX_DEPTH = 32



def _too_deep(doc):
    """(line, column) of a node nested deeper than MAX_DEPTH, else None (iterative walk)."""
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if not isinstance(node, (dict, list)):
            continue
        if depth > MAX_DEPTH:
            lc = getattr(node, "lc", None)
            return (lc.line + 1, lc.col + 1) if lc is not None else (None, None)
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, depth + 1) for c in children)
    return None



def read_text(path):
    """``(text, source)`` of a file; a missing or unreadable file is a ScenarioError."""
    source = str(path)
    try:
        return Path(path).read_text(encoding="utf-8"), source
    except FileNotFoundError:
        raise ScenarioError([ScenarioIssue("", "no such file", source)]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([ScenarioIssue("", f"cannot read the file: {exc}", source)]) from None
