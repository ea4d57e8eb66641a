"""Copies flagged: how alike the students' exercise files are (issue 30).

For every exercise and every pair of students, the two files are compared after
normalising them:

- the source is parsed (``ast``); docstrings and comments are dropped, every name the
  student chose (variables, arguments, functions) becomes ``_`` and every literal
  (number, string) ``0``; attribute names (``np.where``, ``.sum``) and the operators stay,
  since they are the solution's content;
- the normalised source is a list of tokens (the node types, operators and attribute
  names of a pre-order walk), and its *shingles* the runs of ``K`` = 6 tokens;
- the similarity of two files is the Jaccard index of their shingle sets
  (|A ∩ B| / |A ∪ B|, 1 for the same normalised source).

A pair is listed when the similarity is at least ``THRESHOLD`` = 0.9: ``identical`` (the
same bytes), ``identical when normalised`` (renamed variables, other numbers or comments),
``near-identical`` (above the threshold).  A file that is still the shipped stub, or that
does not parse, is left out (the stubs are the same for everyone).  Points are not
changed: the teacher decides.  Why 0.9: two correct solutions written apart (the
vectorised and the plain-loop alternatives) score below 0.5 on every exercise; a copy
with renamed variables scores 1; one statement added or changed in a file of ~10 lines
keeps ~0.8-0.95 (the self-check measures both sides).
"""
from __future__ import annotations

import ast
import csv
import itertools
from pathlib import Path

K = 6
THRESHOLD = 0.9
COLUMNS = ("exercise", "student_a", "student_b", "similarity", "kind")


class _Strip(ast.NodeTransformer):
    """Names to ``_``, literals to ``0``, docstrings out."""

    def visit_Name(self, node):
        return ast.copy_location(ast.Name(id="_", ctx=node.ctx), node)

    def visit_arg(self, node):
        node.arg, node.annotation = "_", None
        return node

    def visit_Constant(self, node):
        return ast.copy_location(ast.Constant(value=0), node)

    def _body(self, node):
        body = node.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
        return node

    def visit_FunctionDef(self, node):
        node.name = "_"
        return self.generic_visit(self._body(node))

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_ClassDef(self, node):
        node.name = "_"
        return self.generic_visit(self._body(node))

    def visit_Module(self, node):
        return self.generic_visit(self._body(node))

    def visit_alias(self, node):
        node.asname = None
        return node


def tokens(source: str):
    """The normalised token list of ``source``; None if it does not parse."""
    try:
        tree = _Strip().visit(ast.parse(source))
    except (SyntaxError, ValueError, RecursionError):
        return None
    out = []
    for node in ast.walk(tree):
        out.append(type(node).__name__)
        if isinstance(node, ast.Attribute):
            out.append("." + node.attr)
        elif isinstance(node, ast.alias):
            out.append(node.name)
    return out


def shingles(toks):
    if len(toks) < K:
        return {tuple(toks)}
    return {tuple(toks[i:i + K]) for i in range(len(toks) - K + 1)}


def jaccard(a: set, b: set) -> float:
    return len(a & b) / len(a | b) if (a or b) else 1.0


def compare(files: dict, stub_tokens=None):
    """[(student_a, student_b, similarity, kind)] of the flagged pairs among ``files``
    {student: source} of one exercise."""
    norm = {}
    for student, src in files.items():
        t = tokens(src)
        if t is None or (stub_tokens is not None and t == stub_tokens):
            continue
        norm[student] = (src, t, shingles(t))
    out = []
    for a, b in itertools.combinations(sorted(norm), 2):
        (sa, ta, ha), (sb, tb, hb) = norm[a], norm[b]
        if sa == sb:
            out.append((a, b, 1.0, "identical"))
        elif ta == tb:
            out.append((a, b, 1.0, "identical when normalised"))
        else:
            sim = jaccard(ha, hb)
            if sim >= THRESHOLD:
                out.append((a, b, round(sim, 3), "near-identical"))
    return out


def class_report(students: dict, exercises, stubs: Path | None = None):
    """[(exercise, student_a, student_b, similarity, kind)] over a class: ``students``
    {name: folder}; ``stubs`` the folder of the shipped stubs (left out when unchanged)."""
    rows = []
    for ex in exercises:
        files = {}
        for name, folder in students.items():
            p = Path(folder) / f"{ex}.py"
            if p.is_file() and not p.is_symlink():
                files[name] = p.read_text(errors="replace")
        stub = stubs / f"{ex}.py" if stubs is not None else None
        stub_tokens = tokens(stub.read_text()) if stub is not None and stub.is_file() else None
        rows += [(ex, a, b, s, k) for a, b, s, k in compare(files, stub_tokens)]
    return rows


def write_csv(rows, path: Path):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for ex, a, b, s, k in rows:
            w.writerow([ex, a, b, f"{s:.3f}", k])
