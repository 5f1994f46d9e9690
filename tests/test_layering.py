"""The layering (docs/architecture.md, "Layers"), enforced by reading every import.

``contract`` imports the standard library only; ``controllers`` numpy and ``contract``
(numba only in its kernel modules, lazily); ``robot`` MuJoCo, dm_control, numpy,
``contract`` and ``models``; ``sim2real`` may add ``robot``, ``controllers`` and the CAN
libraries; nothing but ``animat`` itself imports ``animat``. Private attributes of another
package are never read.
"""

import ast
import pathlib
import re
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
STDLIB = set(sys.stdlib_module_names) | {"__future__"}

ALLOWED = {
    "contract": set(),
    "models": set(),
    "controllers": {"numpy", "contract", "controllers"},
    "robot": {"numpy", "mujoco", "dm_control", "contract", "models", "robot"},
    "sim2real": {
        "numpy",
        "can",
        "cantools",
        "isotp",
        "contract",
        "robot",
        "controllers",
        "sim2real",
    },  # fmt: skip
}
#: Modules that may import numba (lazily, inside a function), or pytest (its test helpers).
NUMBA = re.compile(r"controllers/_\w*kernels\.py$")


def imports(path: pathlib.Path) -> list[tuple[str, int, bool]]:
    """(top-level module, line, at module level) of every import in a file."""
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name.split(".")[0], node.lineno, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module.split(".")[0], node.lineno, id(node) in top))
    return out


def files(package: str) -> list[pathlib.Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", list(ALLOWED))
def test_package_imports_only_what_its_layer_may(package):
    bad = []
    for path in files(package):
        rel = path.relative_to(ROOT).as_posix()
        for mod, line, at_top in imports(path):
            if mod in STDLIB or mod in ALLOWED[package]:
                continue
            if mod == "numba" and NUMBA.search(rel) and not at_top:
                continue
            if mod == "pytest" and rel == "sim2real/testing.py" and not at_top:
                continue  # the CAN test fixtures, for this project's and users' tests
            bad.append(f"{rel}:{line} imports {mod}")
    assert not bad, "\n".join(bad)


def test_nothing_imports_animat():
    bad = [
        f"{p.relative_to(ROOT)}:{line}"
        for package in ALLOWED
        for p in files(package)
        for mod, line, _ in imports(p)
        if mod == "animat"
    ]
    assert not bad, bad


def test_the_layering_test_sees_a_violation(tmp_path):
    bad = tmp_path / "x.py"
    bad.write_text("import os\n\ndef f():\n    from robot.sim import SimRobot\n")
    assert ("robot", 4, False) in imports(bad) and ("os", 1, True) in imports(bad)


#: Underscored names that are public API (namedtuple's).
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make"}


def private_names(package: str) -> set[str]:
    """Every private name a package defines: functions, methods, classes, attributes."""
    out = set()
    for path in files(package):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                out.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                out.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                out.add(node.id)
            elif isinstance(node, ast.alias):
                out.add((node.asname or node.name).split(".")[-1])
    return {n for n in out if n.startswith("_")}


def test_no_private_attribute_of_another_package_is_read():
    """``obj._name`` reads only private names defined in the same package: whatever crosses a
    package boundary is public API (a module-private helper module, ``_kernels``, counts as
    the package's own)."""
    bad = []
    for package in (*ALLOWED, "animat"):
        own = private_names(package)
        for path in files(package):
            for node in ast.walk(ast.parse(path.read_text())):
                if (
                    isinstance(node, ast.Attribute)
                    and node.attr.startswith("_")
                    and not node.attr.startswith("__")
                    and node.attr not in own
                    and node.attr not in NAMEDTUPLE_API
                ):
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: .{node.attr}")
    assert not bad, "\n".join(bad)


def test_the_private_read_check_sees_a_cross_package_read():
    assert "_last_as" in private_names("controllers")
    assert "_last_as" not in private_names("animat")


#: Optional extras of ``animat``: the modules that may import them, and whether at module
#: level (``animat.gym`` does, guarded; the others inside functions only).
OPTIONAL = {
    "ray": {"animat/executors.py": False, "animat/bench_executors.py": False},
    "gymnasium": {"animat/gym.py": True, "animat/bench_gym.py": False},
}


def test_optional_extras_stay_optional():
    """Ray is imported only inside ``animat.executors``' functions and gymnasium only by
    ``animat.gym``: animat, its CLI and the local executor work without either."""
    bad = []
    for package in (*ALLOWED, "animat"):
        for path in files(package):
            rel = str(path.relative_to(ROOT))
            for mod, line, top in imports(path):
                if mod not in OPTIONAL:
                    continue
                allowed = OPTIONAL[mod]
                if rel not in allowed or (top and not allowed[rel]):
                    bad.append(f"{rel}:{line}: imports {mod}")
    assert not bad, "\n".join(bad)
