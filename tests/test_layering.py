"""Import layering and public docstrings of `src/jaxmarl_pe`, read with `ast` (nothing is imported).

Every `import` statement counts, wherever it sits, except for the optional-dependency rule, which
only looks at imports that run when the module is loaded (outside function bodies). Modules that
do not exist yet are simply not walked.
"""

from __future__ import annotations

import ast
import pathlib
import sys

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "jaxmarl_pe"
ENV_THIRD_PARTY = {"jax", "numpy", "flax"}
# never imported at module level by src (optional, test or bench-only code) ...
OPTIONAL_ROOTS = {
    "benchmarks",
    "experiments",
    "tests",
    "conftest",
    "mpe2",
    "jaxmarl",
    "pettingzoo",
    "matplotlib",
    "tensorboardX",
}
# ... except these in the logging sink
LOGGER_ALLOWED = {"matplotlib", "tensorboardX"}


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


class _Imports(ast.NodeVisitor):
    """Collects (dotted name, at module level) for every import; `from a import b` gives a and a.b."""

    def __init__(self, module: str, is_package: bool):
        self.package = module if is_package else module.rpartition(".")[0]
        self.found: list[tuple[str, bool]] = []
        self.depth = 0

    def _function(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_Import(self, node):
        self.found += [(alias.name, self.depth == 0) for alias in node.names]

    def visit_ImportFrom(self, node):
        if node.level:
            base = self.package.split(".")
            base = ".".join(base[: len(base) - (node.level - 1)])
            base = f"{base}.{node.module}" if node.module else base
        else:
            base = node.module
        self.found.append((base, self.depth == 0))
        self.found += [(f"{base}.{alias.name}", self.depth == 0) for alias in node.names if alias.name != "*"]


def _parse_all():
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = _module_name(path)
        tree = ast.parse(path.read_text(), filename=str(path))
        visitor = _Imports(name, path.name == "__init__.py")
        visitor.visit(tree)
        modules[name] = (path, tree, visitor.found)
    return modules


MODULES = _parse_all()


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _imports(module: str, top_level_only: bool = False) -> list[str]:
    return sorted({name for name, top in MODULES[module][2] if top or not top_level_only})


def _violations(modules, forbidden) -> list[str]:
    """'module -> import' for every import of `modules` for which forbidden(module, import) holds."""
    return [f"{m} -> {i}" for m in modules for i in _imports(m) if forbidden(m, i)]


def _modules_within(prefix: str) -> list[str]:
    return [m for m in MODULES if _within(m, prefix)]


def _ours(name: str) -> bool:
    return _within(name, "jaxmarl_pe")


def test_the_walk_sees_the_package():
    assert {"jaxmarl_pe", "jaxmarl_pe.envs", "jaxmarl_pe.envs.base", "jaxmarl_pe.envs.physics"} <= set(MODULES)
    assert "jaxmarl_pe.envs.base -> jaxmarl_pe.envs.physics" in _violations(["jaxmarl_pe.envs.base"], lambda m, i: True)


def test_envs_import_only_jax_numpy_flax_stdlib_and_envs():
    def forbidden(_, name):
        root = name.partition(".")[0]
        if _ours(name):
            return not _within(name, "jaxmarl_pe.envs")
        return root not in ENV_THIRD_PARTY and root not in sys.stdlib_module_names

    assert _violations(_modules_within("jaxmarl_pe.envs"), forbidden) == []


def test_env_core_imports_no_scenario_and_scenarios_not_each_other():
    core = [m for m in ("jaxmarl_pe.envs.physics", "jaxmarl_pe.envs.base", "jaxmarl_pe.envs.spaces") if m in MODULES]
    assert "jaxmarl_pe.envs.physics" in core
    assert _violations(core, lambda _, i: _within(i, "jaxmarl_pe.envs.scenarios")) == []
    scenarios = [m for m in _modules_within("jaxmarl_pe.envs.scenarios") if m != "jaxmarl_pe.envs.scenarios"]
    assert len(scenarios) >= 2
    assert _violations(scenarios, lambda m, i: _within(i, "jaxmarl_pe.envs.scenarios") and not _within(i, m)) == []


@pytest.mark.parametrize(
    "owner,allowed",
    [
        ("jaxmarl_pe.buffer", ("jaxmarl_pe.buffer",)),
        ("jaxmarl_pe.networks", ("jaxmarl_pe.networks", "jaxmarl_pe.distributions")),
        ("jaxmarl_pe.distributions", ("jaxmarl_pe.networks", "jaxmarl_pe.distributions")),
    ],
)
def test_generic_modules_import_no_other_package_module(owner, allowed):
    def forbidden(_, name):
        return _ours(name) and not any(_within(name, a) for a in allowed)

    assert _violations(_modules_within(owner), forbidden) == []


@pytest.mark.parametrize("module,third_party", [("jaxmarl_pe.atomic", set()), ("jaxmarl_pe.stats", {"numpy"})])
def test_the_shared_helpers_import_nothing_heavy(module, third_party):
    """atomic (every save) and stats (every interval) import no package module and nothing beyond the stdlib
    (and numpy for stats), so any module, an env's included, may use them."""

    def forbidden(_, name):
        return _ours(name) or name.partition(".")[0] not in set(sys.stdlib_module_names) | third_party

    assert module in MODULES and _violations([module], forbidden) == []


def test_algorithms_know_no_env_or_driver_and_only_replay_the_buffer():
    banned = [
        "jaxmarl_pe.envs",
        "jaxmarl_pe.fused",
        "jaxmarl_pe.train",
        "jaxmarl_pe.checkpoint",
        "jaxmarl_pe.logger",
        "jaxmarl_pe.evaluate",
        "jaxmarl_pe.play",
        "jaxmarl_pe.cli",
        "jaxmarl_pe.placement",
        "jaxmarl_pe.rundir",
    ]
    assert _violations(_modules_within("jaxmarl_pe.algos"), lambda _, i: any(_within(i, b) for b in banned)) == []
    others = [m for m in _modules_within("jaxmarl_pe.algos") if m != "jaxmarl_pe.algos.replay"]
    assert _violations(others, lambda _, i: _within(i, "jaxmarl_pe.buffer")) == []


# Each algorithm family and the modules it owns; `algos.common` and `algos.replay` are what they share, `algos.learner`
# the registry.
FAMILIES = {
    "maddpg": (
        "jaxmarl_pe.algos.maddpg",
        "jaxmarl_pe.algos.maddpg_config",
        "jaxmarl_pe.algos.maddpg_switches",
        "jaxmarl_pe.algos.maddpg_update",
        "jaxmarl_pe.algos.losses",
        "jaxmarl_pe.algos.infer",
        "jaxmarl_pe.algos.popart",
    ),
    "dqn": ("jaxmarl_pe.algos.dqn",),
    "onpolicy": ("jaxmarl_pe.algos.onpolicy", "jaxmarl_pe.algos.pg_losses", "jaxmarl_pe.algos.ppo"),
}


def test_no_algorithm_imports_another_and_common_imports_none():
    owner = {m: family for family, mods in FAMILIES.items() for m in mods}
    assert set(owner) <= set(MODULES) and set(_modules_within("jaxmarl_pe.algos")) - set(owner) == {
        "jaxmarl_pe.algos",
        "jaxmarl_pe.algos.common",
        "jaxmarl_pe.algos.learner",
        "jaxmarl_pe.algos.replay",
    }

    def forbidden(module, name):
        other = next((owner[m] for m in owner if _within(name, m)), None)
        return other is not None and (module not in owner or other != owner[module])

    within = [m for m in _modules_within("jaxmarl_pe.algos") if m != "jaxmarl_pe.algos.learner"]
    assert _violations(within, forbidden) == []


@pytest.mark.parametrize(
    "target,importers",
    [
        ("jaxmarl_pe.checkpoint", ("jaxmarl_pe.train", "jaxmarl_pe.evaluate", "jaxmarl_pe.prune")),
        ("jaxmarl_pe.checkpoint_leaves", ("jaxmarl_pe.checkpoint",)),
        ("jaxmarl_pe.checkpoint_fsync", ("jaxmarl_pe.checkpoint",)),
        ("jaxmarl_pe.logger", ("jaxmarl_pe.train", "jaxmarl_pe.evaluate")),
        ("jaxmarl_pe.train", ("jaxmarl_pe.evaluate",)),
        ("jaxmarl_pe.fused", ("jaxmarl_pe.train", "jaxmarl_pe.evaluate")),
    ],
)
def test_only_the_drivers_import(target, importers):
    def forbidden(module, name):
        return _within(name, target) and not _within(module, target) and module not in importers

    assert _violations(list(MODULES), forbidden) == []


def test_no_optional_or_test_code_at_module_level():
    bad = []
    for module in MODULES:
        allowed = LOGGER_ALLOWED if module == "jaxmarl_pe.logger" else set()
        bad += [
            f"{module} -> {name}"
            for name in _imports(module, top_level_only=True)
            if name.partition(".")[0] in OPTIONAL_ROOTS - allowed
        ]
    assert bad == []


# --- docstrings ----------------------------------------------------------------------------------


def _classes():
    """Class name -> ClassDef for every class in src (names are unique enough for base lookup)."""
    return {
        node.name: node for _, tree, _ in MODULES.values() for node in ast.walk(tree) if isinstance(node, ast.ClassDef)
    }


def _documented_in_base(cls: ast.ClassDef, method: str, classes: dict, seen=()) -> bool:
    """True when a base class of `cls` defined in src documents `method` (an override inherits it)."""
    for base in cls.bases:
        name = base.id if isinstance(base, ast.Name) else getattr(base, "attr", None)
        parent = classes.get(name)
        if parent is None or name in seen:
            continue
        for node in parent.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == method:
                if ast.get_docstring(node):
                    return True
        if _documented_in_base(parent, method, classes, seen + (name,)):
            return True
    return False


def test_every_public_function_has_a_docstring():
    classes = _classes()
    missing = []
    for module, (path, tree, _) in MODULES.items():
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
                if not ast.get_docstring(node):
                    missing.append(f"{module}.{node.name}")
            elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                for item in node.body:
                    if (
                        isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef))
                        and not item.name.startswith("_")
                        and not ast.get_docstring(item)
                        and not _documented_in_base(node, item.name, classes)
                    ):
                        missing.append(f"{module}.{node.name}.{item.name} (line {item.lineno})")
    assert missing == [], "public functions without a docstring:\n" + "\n".join(missing)
