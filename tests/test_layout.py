"""The package's layering rule, checked: folders are layers (ward -> planning -> paths ->
simulation -> sessions -> experiments -> app -> cli), each imports only earlier ones, only cli
parses arguments or prints, nothing below app loads viser or trimesh, every `__all__` imports."""

from __future__ import annotations

import ast
import importlib
import importlib.metadata
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import medagv_viz

ROOT = Path(medagv_viz.__file__).parent
LAYERS = ("ward", "planning", "paths", "simulation", "sessions", "experiments", "app", "cli")
HEADLESS = ("ward", "planning", "paths", "simulation", "sessions", "experiments")
SOURCES = sorted(p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts)


def _layer(path: Path) -> str | None:
    parts = path.relative_to(ROOT).parts
    return parts[0] if len(parts) > 1 else None


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def test_every_source_file_lies_in_a_layer() -> None:
    top = {p.relative_to(ROOT).parts[0] for p in SOURCES}
    assert top == {*LAYERS, "__init__.py", "__main__.py"}, "a folder or module outside the layers"


def test_each_folder_imports_only_earlier_folders() -> None:
    bad = []
    for path in SOURCES:
        layer = _layer(path)
        if layer is None:
            continue
        allowed = set(LAYERS[: LAYERS.index(layer) + 1])
        for line, module in _imports(ast.parse(path.read_text())):
            parts = module.split(".")
            if parts[0] == "medagv_viz" and len(parts) > 1 and parts[1] not in allowed:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert not bad, "\n".join(bad)


def test_only_cli_parses_arguments_or_prints() -> None:
    bad = []
    for path in SOURCES:
        if _layer(path) == "cli":
            continue
        tree = ast.parse(path.read_text())
        for line, module in _imports(tree):
            if module.split(".")[0] in ("argparse", "optparse", "click"):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in ("print", "input")
            ):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} calls {node.func.id}()")
    assert not bad, "\n".join(bad)


def test_headless_layers_do_not_load_viser_or_trimesh() -> None:
    """In a fresh interpreter: importing every layer below app leaves viser and trimesh out."""
    code = (
        "import importlib, json, sys\n"
        f"for name in {HEADLESS!r}:\n"
        "    importlib.import_module('medagv_viz.' + name)\n"
        "print(json.dumps(sorted(m for m in ('viser', 'trimesh') if m in sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_app_does_load_viser() -> None:
    """The check above can fail: the same probe sees viser once app is imported."""
    code = "import sys, medagv_viz.app; print('viser' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip().splitlines()[-1] == "True"


@pytest.mark.parametrize("layer", LAYERS)
def test_star_import_of_every_package(layer: str) -> None:
    module = importlib.import_module(f"medagv_viz.{layer}")
    namespace: dict[str, object] = {}
    exec(f"from medagv_viz.{layer} import *", namespace)
    exported = getattr(module, "__all__", None)
    assert exported, f"medagv_viz.{layer} has no __all__"
    assert len(set(exported)) == len(exported), "a name listed twice"
    assert set(exported) <= set(namespace)


def test_the_compile_notice_is_one_log_record_the_cli_shows(
    caplog: pytest.LogCaptureFixture, capsys: pytest.CaptureFixture[str]
) -> None:
    """The library never prints: a slow warm-up (numba compiling) is one INFO record, which
    the command line prints as one line; a fast one (the cache loads) says nothing."""
    import logging
    import time

    from medagv_viz.cli import show_library_log
    from medagv_viz.planning import COMPILE_NOTICE, warm_up

    warm_up()  # the kernels are loaded now: later warm-ups are fast
    with caplog.at_level(logging.INFO, logger="medagv_viz"):
        warm_up(notice_after=60.0)
        assert not caplog.records
        show_library_log()
        warm_up(notice_after=0.0)
        deadline = time.monotonic() + 5.0
        while not caplog.records and time.monotonic() < deadline:
            time.sleep(0.01)
    assert [r.getMessage() for r in caplog.records] == [COMPILE_NOTICE]
    assert capsys.readouterr().err.strip().splitlines() == [f"medagv-viz: {COMPILE_NOTICE}"]


def _assigned_self_attributes(function: ast.AST) -> list[tuple[str, int]]:
    found = []
    for node in ast.walk(function):
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign | ast.AugAssign):
            targets = [node.target]
        else:
            continue
        for target in targets:
            for part in ast.walk(target):
                if (
                    isinstance(part, ast.Attribute)
                    and isinstance(part.value, ast.Name)
                    and part.value.id == "self"
                ):
                    found.append((part.attr, part.lineno))
    return found


def test_attributes_are_created_in_init_or_declared_on_the_class() -> None:
    bad = []
    for path in SOURCES:
        for cls in (
            n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.ClassDef)
        ):
            declared = {
                n.target.id
                for n in cls.body
                if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
            }
            declared |= {
                t.id
                for n in cls.body
                if isinstance(n, ast.Assign)
                for t in n.targets
                if isinstance(t, ast.Name)
            }
            methods = [n for n in cls.body if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
            declared |= {m.name for m in methods}  # properties and their setters
            for m in methods:
                if m.name in ("__init__", "__post_init__"):
                    declared |= {a for a, _ in _assigned_self_attributes(m)}
            for m in methods:
                if m.name in ("__init__", "__post_init__"):
                    continue
                for attr, line in _assigned_self_attributes(m):
                    if attr not in declared:
                        where = f"{path.relative_to(ROOT)}:{line}"
                        bad.append(f"{where}: {cls.name}.{attr} first set in {m.name}()")
    assert not bad, "\n".join(bad)


def test_no_private_attributes_of_other_objects() -> None:
    """`x._name` only on self/cls. Allowed: argparse's `_SubParsersAction` (typeshed's only
    name for it), the numba kernel modules, which share the kernels' module-private
    helpers (`k._on_map` ...) the way one module would, and `app/_guard.py`'s one wrap of
    viser's GUI-update handlers (viser 1.1.1 has no public hook to drop the non-value fields
    a websocket client may send; `accept_only_values` says why, its test guards it)."""
    kernels = {"_kernels.py", "_geometry.py", "_form_search.py"}
    viser_hole = {("_guard.py", "_websock_interface"), ("_guard.py", "_incoming_handlers")}
    bad = []
    for path in SOURCES:
        if path.name in kernels and _layer(path) == "planning":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Attribute) and node.attr.startswith("_")):
                continue
            if node.attr.startswith("__") or node.attr == "_SubParsersAction":
                continue
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            if (path.name, node.attr) in viser_hole and _layer(path) == "app":
                continue
            bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert not bad, "\n".join(bad)


def _requirement_names(extras: set[str]) -> set[str]:
    """The distributions pyproject.toml asks for: the core ones and those of `extras`, with
    the extras they pull in (`medagv-viz[export]`), names normalised as in PEP 503."""
    project = tomllib.loads((ROOT.parent / "pyproject.toml").read_text())["project"]
    optional: dict[str, list[str]] = project["optional-dependencies"]
    names, todo, seen = set(), [*project["dependencies"]], set()
    for extra in extras:
        todo += optional[extra]
    while todo:
        requirement = todo.pop()
        name = re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0]
        if _normalised(name) == "medagv-viz":
            for extra in re.findall(r"\[([^\]]*)\]", requirement)[0].split(","):
                if extra not in seen:
                    seen.add(extra)
                    todo += optional[extra.strip()]
        else:
            names.add(_normalised(name))
    return names


def _normalised(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


@pytest.mark.parametrize(
    ("folder", "extras"),
    [("tests", {"test"}), ("medagv_viz", {"test", "bench"})],
)
def test_every_third_party_import_is_declared(folder: str, extras: set[str]) -> None:
    """A fresh `pip install -e ".[test]"` has every library the tests import (and the package
    imports only what its dependencies and extras declare): none may come only from what
    happens to be installed on this machine."""
    declared = _requirement_names(extras)
    local = {"medagv_viz", *(p.stem for p in (ROOT.parent / "tests").glob("*.py"))}
    provides = importlib.metadata.packages_distributions()
    missing = []
    for path in sorted((ROOT.parent / folder).rglob("*.py")):
        for line, module in _imports(ast.parse(path.read_text())):
            top = module.split(".")[0]
            if top in sys.stdlib_module_names or top in local or top == "__future__":
                continue
            dists = {_normalised(d) for d in provides.get(top, [top])}
            if not dists & declared:
                missing.append(f"{path.relative_to(ROOT.parent)}:{line}: {module} ({dists})")
    assert not missing, "\n".join(missing)
