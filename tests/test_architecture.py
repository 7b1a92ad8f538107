"""The tree is the pipeline (CONTRIBUTING.md, "The stage map"): one folder per stage, a stage
imports only the stages before it, every name has one address, and no private name crosses a
stage.  Read from the source with :mod:`ast`, so the tests hold for code never imported."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "ligfit"

#: the stages in pipeline order; a module may import its own stage and those before it
STAGES = ("core", "models", "io", "properties", "stats", "fitting", "predict", "report",
          "export", "datasets", "pipeline", "output", "docs", "cli")
#: modules outside every stage: the package's front door, its version and ``python -m ligfit``
TOP = ("ligfit", "ligfit.__main__", "ligfit._version")
#: the longest chain of top-level imports: 21 modules when the stages were made (from
#: ``ligfit.pipeline`` through ``ligfit.fitting`` and ``ligfit.io.study`` down to
#: ``ligfit.core.errors``); 14 since imports used only in annotations sit under
#: ``if TYPE_CHECKING`` and no module imports a package ``__init__`` of its own stage for one
#: name (now ``ligfit.pipeline`` -> ``ligfit.fitting`` -> ... -> ``ligfit.io.readers`` -> ...
#: -> ``ligfit.core.errors``; the command line imports its commands' stages lazily); it may
#: shrink, never grow
LONGEST_CHAIN = 14


def _name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


FILES = {_name(p): p for p in SRC.rglob("*.py")}
TREES = {m: ast.parse(p.read_text()) for m, p in FILES.items()}


def _source(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    pkg = module.split(".") if FILES[module].name == "__init__.py" else module.split(".")[:-1]
    base = pkg[: len(pkg) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _stage(module: str) -> str:
    return "top" if module in TOP else module.split(".")[1]


def _imports(module: str, *, runtime_only: bool = False) -> set[str]:
    """The ligfit modules ``module`` imports (function-local ones too; with ``runtime_only``
    only those of its top level, outside ``if TYPE_CHECKING``)."""
    tree = TREES[module]
    nodes = ast.walk(tree)
    if runtime_only:
        nodes = (n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom))
    out: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            src = _source(module, node)
            for a in node.names:
                sub = f"{src}.{a.name}"
                out.add(sub if sub in FILES else src)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return {m for m in out if m in FILES and m != module}


def _defined(module: str) -> set[str]:
    names: set[str] = set()
    for n in TREES[module].body:
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(n.name)
        elif isinstance(n, ast.Assign):
            names |= {x.id for t in n.targets for x in ast.walk(t) if isinstance(x, ast.Name)}
        elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
            names.add(n.target.id)
    return names


def _bound_by_import(module: str) -> dict[str, tuple[str, str]]:
    out = {}
    for n in ast.walk(TREES[module]):
        if isinstance(n, ast.ImportFrom):
            src = _source(module, n)
            for a in n.names:
                out[a.asname or a.name] = (src, a.name)
    return out


def _origin(module: str, name: str) -> str:
    """The module that defines ``name`` as imported from ``module`` (following imports)."""
    seen = 0
    while module in FILES and seen < 50:
        seen += 1
        if f"{module}.{name}" in FILES or name in _defined(module):
            return module
        src = _bound_by_import(module).get(name)
        if src is None or src[0].split(".")[0] != "ligfit":
            return module
        module, name = src
    return module


def test_no_module_lies_loose_in_the_package():
    loose = {m for m in FILES if m.count(".") == 1 and FILES[m].name != "__init__.py"}
    assert loose == {"ligfit.__main__", "ligfit._version", "ligfit.pipeline"}


def test_every_module_belongs_to_a_stage():
    assert {_stage(m) for m in FILES} - {"top"} == set(STAGES)


def test_a_stage_imports_only_itself_and_the_stages_before_it():
    up = sorted((m, d) for m in FILES if _stage(m) != "top" for d in _imports(m)
                if _stage(d) != "top" and STAGES.index(_stage(d)) > STAGES.index(_stage(m)))
    assert up == []


def test_every_name_has_one_address():
    """A name is imported from where it is defined, or from the curated ``__init__`` of the
    package that defines it; no module passes on another module's names."""
    passed_on = []
    for path in list(SRC.rglob("*.py")) + list(SRC.parents[1].glob("tests/*.py")) \
            + list(SRC.parents[1].glob("benchmarks/*.py")):
        me = _name(path) if path.is_relative_to(SRC) else None
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or (node.level and me is None):
                continue
            src = _source(me, node) if node.level else (node.module or "")
            if src not in FILES or src == "ligfit":
                continue
            for a in node.names:
                home = _origin(src, a.name)
                curated = FILES[src].name == "__init__.py" and (
                    home == src or home.startswith(src + "."))
                if home != src and not curated:
                    passed_on.append(f"{path.name}: {a.name} from {src} (defined in {home})")
    assert passed_on == []


def test_a_stage_package_exports_only_its_own_names():
    foreign = []
    for m, p in FILES.items():
        if p.name != "__init__.py" or m == "ligfit":
            continue
        for n in TREES[m].body:
            if isinstance(n, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id == "__all__" for t in n.targets):
                for e in n.value.elts:  # type: ignore[attr-defined]
                    home = _origin(m, e.value)
                    if not (home == m or home.startswith(m + ".")):
                        foreign.append(f"{m}.__all__: {e.value} (defined in {home})")
    assert foreign == []


def test_no_private_name_crosses_a_stage():
    crossing = [f"{m}: {a.name} from {_source(m, n)}"
                for m in FILES for n in ast.walk(TREES[m]) if isinstance(n, ast.ImportFrom)
                for a in n.names
                if a.name.startswith("_") and not a.name.startswith("__")
                and _source(m, n) in FILES and _stage(_source(m, n)) != _stage(m)]
    assert crossing == []


def test_the_fit_record_imports_none_of_its_consumers():
    consumers = {d for d in _imports("ligfit.fitting.result")
                 if _stage(d) in ("predict", "report", "output", "export", "cli")}
    assert consumers == set()


def test_the_longest_import_chain_does_not_grow():
    graph = {m: _imports(m, runtime_only=True) for m in FILES}

    @functools.cache
    def depth(m: str) -> int:
        return 1 + max((depth(d) for d in graph[m]), default=0)

    assert max(depth(m) for m in FILES) <= LONGEST_CHAIN
