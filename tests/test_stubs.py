"""The native module's stubs (`python/deltahands/_native.pyi`) carry the docstrings of the
native classes, as written in Rust, so the API reference (mkdocstrings reads the stubs) and
`help()` say the same. `python tests/test_stubs.py --write` copies them into the stubs."""

import ast
import inspect
import os
import sys

import deltahands as dh

STUB = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python", "deltahands", "_native.pyi")
CLASSES = {"HandSpec": dh.HandSpec, "Synergy": dh.Synergy}


def _members(tree):
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name in CLASSES:
            yield node.name, None, node
            for f in node.body:
                if isinstance(f, ast.FunctionDef):
                    yield node.name, f.name, f


def _runtime_doc(cls_name, member):
    obj = (
        CLASSES[cls_name]
        if member is None
        else getattr(CLASSES[cls_name], "__init__" if member == "__init__" else member)
    )
    doc = CLASSES[cls_name].__doc__ if member == "__init__" else obj.__doc__
    return inspect.cleandoc(doc) if doc else None


def test_stub_docstrings_match_the_native_classes():
    tree = ast.parse(open(STUB).read())
    missing, differ = [], []
    for cls, member, node in _members(tree):
        if member == "__init__":
            continue
        want = _runtime_doc(cls, member)
        got = ast.get_docstring(node)
        if want is None:
            missing.append(f"{cls}.{member or ''} has no docstring in Rust")
        elif got != want:
            differ.append(f"{cls}.{member or ''}")
    assert not missing, missing
    assert not differ, (
        f"stub docstrings differ from the native ones: {differ}; run `python tests/test_stubs.py --write`"
    )


def write():
    """Rewrite the stubs' class and member docstrings from the native classes."""
    lines = open(STUB).read().split("\n")
    tree = ast.parse("\n".join(lines))
    edits = []
    for cls, member, node in _members(tree):
        if member == "__init__":
            continue
        doc = _runtime_doc(cls, member)
        first = node.body[0]
        has = (
            isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str)
        )
        indent = " " * (node.col_offset + 4)
        text = (
            [indent + '"""' + doc.replace("\n", "\n" + indent) + '"""']
            if "\n" in doc
            else [indent + '"""' + doc + '"""']
        )
        text = "\n".join(text).split("\n")
        if has:
            edits.append((first.lineno - 1, first.end_lineno, text))
        elif member is None:
            edits.append((node.lineno, node.lineno, text))  # after the `class X:` line
        else:
            # `def f(...) -> T: ...` on one line: the body moves under it.
            line = lines[node.lineno - 1]
            assert line.rstrip().endswith(": ..."), line
            edits.append((node.lineno - 1, node.lineno, [line.rstrip()[: -len(" ...")]] + text))
    for start, end, text in sorted(edits, reverse=True):
        lines[start:end] = text
    open(STUB, "w").write("\n".join(lines))


if __name__ == "__main__" and "--write" in sys.argv:
    write()
