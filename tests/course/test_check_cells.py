"""No check cell that cannot fail (issue 29): every assert of a cell tagged ``check`` must
depend on a value the notebook computed.

Static analysis of the notebook's code: a name is *computed* when an earlier statement binds
it to a computation (a call, a lookup, a comprehension), to a name imported from the engine
(``mps``, ``app``, ``lessons``, the student's exercise modules) or to another computed
name; a name bound to a literal (``H = 0.2``) and the names of other libraries (numpy) are
not.  So an assert computed from literals alone, in the assert itself, is refused.  Each operand of an assert's top-level ``and``
is judged by itself, so ``assert round(np.pi * 2.1**2, 1) == 13.9 and err < 0.1`` fails on
its first half.  What static analysis cannot see (an assert true by construction of
computed values, such as ``C(10 dt) == 10 C(dt)``) is fixed in the lessons by reading them;
this test catches the kind that needs no reading.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LESSONS = sorted((ROOT / "lessons").glob("[0-9][0-9]*_*.ipynb"))
#: modules whose names carry the notebook's computation (the engine, the views, the course)
ENGINE_MODULES = ("mps", "app", "lessons", "exercises", "ex0", "ex1")


def _code(src: str) -> str:
    """The cell's Python: IPython magics and shell lines blanked."""
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                     for line in src.splitlines())


#: nodes of a literal expression: constants and arithmetic on them (no call, no lookup)
LITERAL = (ast.Constant, ast.Tuple, ast.List, ast.Set, ast.Dict, ast.UnaryOp, ast.BinOp,
           ast.operator, ast.unaryop, ast.expr_context, ast.Name)


def _literal(node) -> bool:
    return all(isinstance(n, LITERAL) for n in ast.walk(node))


def _names(node) -> set:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _bound(target) -> set:
    """Names a target binds or mutates (``a``, ``a, b``, ``a[k]``, ``a.x``)."""
    if isinstance(target, ast.Name):
        return {target.id}
    if isinstance(target, (ast.Tuple, ast.List)):
        return set().union(*(_bound(t) for t in target.elts)) if target.elts else set()
    if isinstance(target, ast.Starred):
        return _bound(target.value)
    if isinstance(target, (ast.Subscript, ast.Attribute)):
        return _bound(target.value)
    return set()


class Flow:
    """Which names hold computed values, statement by statement."""

    def __init__(self):
        self.computed = set()

    def depends(self, node) -> bool:
        return bool(node is not None and _names(node) & self.computed)

    def makes(self, node) -> bool:
        """Whether binding a name to ``node`` gives it a computed value: ``node`` uses a
        computed name or computes something itself (a call, a lookup, a comprehension)."""
        return self.depends(node) or not _literal(node)

    def visit(self, stmts, on_assert=None):
        for s in stmts:
            self.statement(s, on_assert)

    def statement(self, s, on_assert):
        if isinstance(s, ast.Import):
            for a in s.names:
                if a.name.split(".")[0].startswith(ENGINE_MODULES):
                    self.computed.add((a.asname or a.name).split(".")[0])
        elif isinstance(s, ast.ImportFrom):
            mod = (s.module or "")
            if s.level or mod.split(".")[0].startswith(ENGINE_MODULES):
                self.computed.update(a.asname or a.name for a in s.names)
        elif isinstance(s, (ast.Assign, ast.AugAssign, ast.AnnAssign)):
            targets = s.targets if isinstance(s, ast.Assign) else [s.target]
            if (s.value is not None and self.makes(s.value)) or (
                    isinstance(s, ast.AugAssign) and self.depends(s.target)):
                for t in targets:
                    self.computed |= _bound(t)
        elif isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if self.depends(s):
                self.computed.add(s.name)
            # a function the engine calls back may fill an outer list: results.append(x)
            for n in ast.walk(s):
                if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and \
                        isinstance(n.func.value, ast.Name) and \
                        any(not _literal(a) for a in n.args):
                    self.computed.add(n.func.value.id)
        elif isinstance(s, (ast.For, ast.AsyncFor)):
            if self.makes(s.iter):
                self.computed |= _bound(s.target)
            self.visit(s.body, on_assert)
            self.visit(s.orelse, on_assert)
            self.visit(s.body, None)      # a second pass: values a loop carried over
        elif isinstance(s, (ast.With, ast.AsyncWith)):
            for item in s.items:
                if item.optional_vars is not None and self.makes(item.context_expr):
                    self.computed |= _bound(item.optional_vars)
            self.visit(s.body, on_assert)
        elif isinstance(s, (ast.If, ast.While)):
            self.visit(s.body, on_assert)
            self.visit(s.orelse, on_assert)
        elif isinstance(s, ast.Try):
            self.computed.update(h.name for h in s.handlers if h.name)  # a raised error
            for block in (s.body, *[h.body for h in s.handlers], s.orelse, s.finalbody):
                self.visit(block, on_assert)
        elif isinstance(s, ast.Expr) and isinstance(s.value, ast.Call):
            # obj.append(x), obj.update(x): obj holds what it was given
            f = s.value.func
            if isinstance(f, ast.Attribute) and (self.depends(s.value) or any(
                    not _literal(a) for a in s.value.args)):
                self.computed |= _bound(f.value)
        elif isinstance(s, ast.Assert) and on_assert is not None:
            on_assert(s, self)
        if isinstance(s, ast.Assert) or not hasattr(s, "value"):
            return
        # walrus bindings anywhere in the statement
        for n in ast.walk(s):
            if isinstance(n, ast.NamedExpr) and self.makes(n.value):
                self.computed.add(n.target.id)


def _conjuncts(test):
    if isinstance(test, ast.BoolOp) and isinstance(test.op, ast.And):
        return [c for v in test.values for c in _conjuncts(v)]
    return [test]


def constant_asserts(cells) -> list:
    """[(cell index, assert text)] of every assert (operand of a top-level ``and``) in a
    ``check`` cell of ``cells`` [(source, is_check), ...] that depends on no computed value."""
    flow, bad = Flow(), []
    for k, (src, is_check) in enumerate(cells):
        tree = ast.parse(_code(src))

        def on_assert(node, fl, k=k, src=src):
            for c in _conjuncts(node.test):
                if not fl.depends(c):
                    bad.append((k, ast.get_source_segment(_code(src), c) or ast.dump(c)))

        flow.visit(tree.body, on_assert if is_check else None)
    return bad


def _cells(path):
    import nbformat
    nb = nbformat.read(path, as_version=4)
    return [(c.source, "check" in c.get("metadata", {}).get("tags", []))
            for c in nb.cells if c.cell_type == "code"]


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_every_check_depends_on_a_computed_value(path):
    bad = constant_asserts(_cells(path))
    assert not bad, (f"{path.name}: check asserts that depend on no value the notebook "
                     "computed (they cannot fail):\n" +
                     "\n".join(f"  code cell {k}: {text}" for k, text in bad))


def test_the_analysis_catches_constants_and_passes_the_engine():
    cells = [("%matplotlib inline\nimport numpy as np\nfrom mps.scenes.weir import class_scene\n"
              "H = 0.2\nscene = class_scene()\nrows = []\nfor s in (1, 2):\n"
              "    rows.append(scene.n * s)\nlam = np.sqrt(2.44)\n"
              "def f(x):\n    return x ** 2\ndef g(x):\n    return scene.l0 * x\n", False),
             ("assert round(np.pi * 2.1**2, 1) == 13.9\n"
              "assert H > 0.1 and scene.n > 0\n"
              "assert rows[1] == 2 * rows[0]\n"
              "assert round(lam, 2) == 1.56 and round(np.sqrt(2.44), 2) == 1.56\n"
              "assert f(2) == 4 and g(2) > 0\n"
              "m = max(rows)\nassert m > 0\n"
              "for r in rows:\n    assert r > 0\n", True)]
    got = [text for _, text in constant_asserts(cells)]
    assert got == ["round(np.pi * 2.1**2, 1) == 13.9", "H > 0.1",
                   "round(np.sqrt(2.44), 2) == 1.56", "f(2) == 4"]
