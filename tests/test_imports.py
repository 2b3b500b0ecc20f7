"""The package's import graph has no cycle (issue 14): every import in src/splitcell and
kernels/ (module level and inside functions) is an edge; a strongly connected component of more
than one module, or a module importing itself, is a cycle."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def modules() -> dict[str, Path]:
    out = {}
    for base, pkg in ((ROOT / "src" / "splitcell", "splitcell"), (ROOT / "kernels", "splitcell.kernels")):
        for p in base.rglob("*.py"):
            parts = list(p.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg, *parts])] = p
    return out


def edges(name: str, path: Path, known: set[str]) -> set[str]:
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(here[: len(here) - node.level + 1]) if node.level else ""
            mod = ".".join(x for x in (base, node.module or "") if x)
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known and t != "splitcell" and t != name}
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_cycle():
    """The finder itself: a -> b -> c -> a is one cycle, d -> a none."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    mods = modules()
    graph = {m: edges(m, p, set(mods)) for m, p in mods.items()}
    assert "splitcell.runner" in graph and graph["splitcell.runner"], "the graph is empty: the parser is broken"
    found = cycles(graph)
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_every_subpackage_is_installed():
    """pyproject.toml lists its packages by hand (the kernels live outside src/): every folder of
    src/splitcell with an __init__.py must be among them, or a plain `pip install .` (the README's
    first command, and the GPU machines' install) lacks it."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    src = ROOT / "src"
    found = {".".join(p.parent.relative_to(src).parts) for p in (src / "splitcell").rglob("__init__.py")}
    assert "splitcell" in found and found <= listed, f"not installed: {sorted(found - listed)} (add them to pyproject.toml)"


def test_statistics_modules_are_leaves():
    """stats.py imports nothing from the package, transient.py only stats (leaf modules: the
    analysis and the measurement objects import them, never the reverse)."""
    mods = modules()
    known = set(mods)
    assert edges("splitcell.stats", mods["splitcell.stats"], known) == set()
    assert edges("splitcell.transient", mods["splitcell.transient"], known) <= {"splitcell.stats"}
    assert "splitcell.stats" in edges("splitcell.transient", mods["splitcell.transient"], known), "the parser is broken"


# the word of one cell in the code of all: only the cell's own files, the registry and the schema
CELL_WORD = "couette"
CELL_WORD_ALLOWED = {"cells/couette.py", "cells/couette_analysis.py", "cells/__init__.py", "scene.py"}


def cell_word_lines(roots: dict[str, Path], word: str, allowed: set[str]) -> list[str]:
    """'file:line: text' of every line naming `word` (any case) outside the allowed files
    (paths relative to each root; cells/<word>*.py counts as the cell's own)."""
    out = []
    for label, base in roots.items():
        for p in sorted(base.rglob("*.py")):
            rel = p.relative_to(base).as_posix()
            if rel in allowed or (rel.startswith(f"cells/{word}") and rel.endswith(".py")):
                continue
            for i, line in enumerate(p.read_text().splitlines(), 1):
                if word in line.lower():
                    out.append(f"{label}/{rel}:{i}: {line.strip()}")
    return out


def test_cell_word_finder_finds_the_word(tmp_path):
    """The finder itself: a stray mention (any case) is found, the cell's own files are not."""
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / "couette_extra.py").write_text("COUETTE = 1\n")
    (tmp_path / "runner.py").write_text("x = 1\n# the Couette cell\n")
    assert cell_word_lines({"t": tmp_path}, CELL_WORD, CELL_WORD_ALLOWED) == ["t/runner.py:2: # the Couette cell"]


def test_no_cell_word_outside_its_files():
    """"couette" is written only in the Couette cell's files (cells/couette*.py), the cell registry
    (cells/__init__.py) and the scene schema (scene.py): the runner, simulation, solver, kernels,
    analysis, campaign and sweep ask the Cell (issue 14)."""
    found = cell_word_lines({"src/splitcell": ROOT / "src" / "splitcell", "kernels": ROOT / "kernels"}, CELL_WORD, CELL_WORD_ALLOWED)
    assert not found, "the cell's word outside its files:\n" + "\n".join(found)


def test_python_dash_m_runs_the_cli(tmp_path):
    """`python -m splitcell` is the CLI: a valid scene validates (exit 0), a bad key is refused
    with the key named and exit status 2 (no traceback)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    ok = subprocess.run([sys.executable, "-m", "splitcell", "validate", str(root / "scenes" / "quick.yaml")],
                        capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text((root / "scenes" / "quick.yaml").read_text().replace("drive:", "drive:\n  omegaa: 1.0", 1))
    r = subprocess.run([sys.executable, "-m", "splitcell", "validate", str(bad)], capture_output=True, text=True, check=False)
    assert r.returncode == 2
    assert "omegaa" in r.stdout + r.stderr and "Traceback" not in r.stderr
