"""The house rules of the code base, checked on the source (issue: "one house").

- no import cycle among the project's modules, counting imports inside functions;
- no module imports another module's ``_private`` name;
- no scene imports the command line; the engine (``mps``) imports neither ``app`` nor the
  benchmark (``benchmarks``);
- the numpy path (``mps.physics``, ``mps.driver``, ``mps.scenes``, ``mps.output.result``,
  ``mps.schemes``) imports no numba at module level (it runs in the browser);
- the floors (issue 25): the engine reads top to bottom, no arrow up (`FLOORS`);
- no section literal outside its scene: the weir's gauged sections (6.02 m, and 4.0 m
  beside it) are numbers of `mps.scenes.weir` only; the rest reads them from the scene.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("mps", "app", "benchmarks")


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            out[module_name(f)] = f
    return out


def imports(path: Path, name: str, known) -> list[tuple[str, list[str], bool]]:
    """(module imported, names taken from it, at module level?) for every import."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    top = set(map(id, tree.body))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, [], id(node) in top))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [a.name for a in node.names]
            # 'from pkg import submodule' is an import of the submodule
            subs = [f"{mod}.{n}" for n in names if f"{mod}.{n}" in known]
            rest = [n for n in names if f"{mod}.{n}" not in known]
            for s in subs:
                out.append((s, [], id(node) in top))
            if rest or not subs:
                out.append((mod, rest, id(node) in top))
    return out


def graph():
    mods = modules()
    g = {}
    for name, path in mods.items():
        deps = set()
        for mod, _, _ in imports(path, name, mods):
            # importing a.b.c runs a, a.b and a.b.c: the deepest project module counts
            parts = mod.split(".")
            for k in range(len(parts), 0, -1):
                cand = ".".join(parts[:k])
                if cand in mods:
                    if cand != name:
                        deps.add(cand)
                    break
        g[name] = deps
    return g


def find_cycle(g):
    WHITE, GREY, BLACK = 0, 1, 2
    colour = {n: WHITE for n in g}
    stack = []

    def visit(n):
        colour[n] = GREY
        stack.append(n)
        for m in sorted(g[n]):
            if colour[m] == GREY:
                return stack[stack.index(m):] + [m]
            if colour[m] == WHITE:
                c = visit(m)
                if c:
                    return c
        stack.pop()
        colour[n] = BLACK
        return None

    for n in sorted(g):
        if colour[n] == WHITE:
            c = visit(n)
            if c:
                return c
    return None


def test_no_import_cycle_counting_imports_inside_functions():
    g = graph()
    # a package's __init__ importing its own submodules is not a circle of the design:
    # a submodule importing a sibling runs the package's __init__ only once
    for n in g:
        g[n] = {m for m in g[n] if not (n.startswith(m + ".") and m + "." in n + ".")}
    cycle = find_cycle(g)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_module_imports_another_modules_private_names():
    mods = modules()
    bad = []
    for name, path in mods.items():
        for mod, names, _ in imports(path, name, mods):
            if mod.split(".")[0] not in PACKAGES or mod == name:
                continue
            for n in names:
                if n.startswith("_") and not n.startswith("__"):
                    bad.append(f"{name} imports {mod}.{n}")
    assert not bad, "\n".join(bad)


def test_scenes_know_no_command_line_and_the_engine_no_views():
    mods = modules()
    bad = []
    for name, path in mods.items():
        if not name.startswith("mps"):
            continue
        for mod, _, _ in imports(path, name, mods):
            root = mod.split(".")[0]
            if root in ("app", "benchmarks"):
                bad.append(f"{name} imports {mod}")
            if name.startswith("mps.scenes") and any("cli" in p for p in mod.split(".")):
                bad.append(f"{name} imports {mod}")
    assert not bad, "\n".join(bad)


def test_numpy_path_imports_no_numba_at_module_level():
    mods = modules()
    bad = []
    for name, path in mods.items():
        if not name.startswith(("mps.physics", "mps.driver.simulate", "mps.scenes",
                                "mps.output.result", "mps.driver.gauges",
                                "mps.driver.hydrograph", "mps.schemes", "mps.run")):
            continue
        for mod, _, top in imports(path, name, mods):
            if top and (mod.split(".")[0] == "numba" or mod.startswith("mps.fast")):
                bad.append(f"{name} imports {mod} at module level")
    assert not bad, "\n".join(bad)


#: the engine's floors, lowest first: a module imports only modules of its own floor or
#: below (in functions too).  The longest prefix names a module's floor.
FLOORS = (
    # the base: errors, parameters, the scheme table, the atomic write
    ("mps.errors", "mps.params", "mps.schemes.table", "mps.output.atomic"),
    # the numerics: the numpy reference, the schemes (numpy function + compiled kernel)
    # and the compiled twin
    ("mps.physics", "mps.schemes", "mps.fast"),
    # scenes as data and their registry
    ("mps.scenes",),
    # the one run spec, the one result format and its provenance
    ("mps.run", "mps.output.result", "mps.output.fields", "mps.output.provenance"),
    # the time loop and its probes
    ("mps.driver",),
    # analysis over runs: ensembles and their statistics, the references
    ("mps.ensemble", "mps.validation"),
    # views: plots, the sweep's table and figure, the course's helpers
    ("mps.output.plotting", "mps.sweep", "mps.course"),
    # the faces
    ("mps.cli", "mps.__main__", "mps"),
)


def floor_of(module: str) -> int | None:
    best, floor = -1, None
    for k, names in enumerate(FLOORS):
        for n in names:
            if (module == n or module.startswith(n + ".")) and len(n) > best:
                best, floor = len(n), k
    return floor


def test_every_engine_module_has_a_floor_and_no_arrow_runs_up():
    g = graph()
    missing = [m for m in g if m.startswith("mps") and floor_of(m) is None]
    assert not missing, f"modules with no floor in FLOORS: {missing}"
    up = [f"{m} (floor {floor_of(m)}) imports {d} (floor {floor_of(d)})"
          for m in sorted(g) if m.startswith("mps")
          for d in sorted(g[m]) if d.startswith("mps") and floor_of(d) > floor_of(m)]
    assert not up, "arrows up:\n" + "\n".join(up)


#: the weir's gauged sections [m] (`mps.scenes.weir.SECTIONS`)
SECTION_LITERALS = (6.02,)
#: where the weir's section numbers may be written: the weir scene (the fact itself)
SECTION_HOMES = ("mps/scenes/weir.py",)


def test_no_section_literal_outside_its_scene():
    bad = []
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = f.relative_to(ROOT).as_posix()
            if rel.startswith(SECTION_HOMES):
                continue
            tree = ast.parse(f.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.Constant) and type(node.value) is float and \
                        node.value in SECTION_LITERALS:
                    bad.append(f"{rel}:{node.lineno}: {node.value!r}")
                # the inflow section as a default: def f(..., inflow=4.0)
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    a = node.args
                    named = list(zip([x.arg for x in a.args][len(a.args) - len(a.defaults):],
                                     a.defaults))
                    named += [(x.arg, d) for x, d in zip(a.kwonlyargs, a.kw_defaults) if d]
                    for arg, d in named:
                        if arg in ("inflow", "outflow") and isinstance(d, ast.Constant) \
                                and d.value is not None:
                            bad.append(f"{rel}:{node.lineno}: {arg}={d.value!r}")
    assert not bad, ("section literals outside mps/scenes/weir.py (read them from the "
                     "scene's info or mps.scenes.weir.SECTIONS):\n" + "\n".join(bad))
