"""The layers of docs/design.md against the imports of every module of ``envs``: a module
imports only modules of its own layer or of the layers below, every module has a layer,
and ``envs`` never imports ``agents`` or ``train``."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DESIGN = (ROOT / "docs" / "design.md").read_text()


def _layers() -> dict[str, int]:
    """Each module of the design's layer table (``envs/x.py``) -> its layer's rank (0 at
    the bottom)."""
    table = DESIGN.split("## Layers", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in table.splitlines() if line.startswith("| ")][1:]  # no header
    ranks = {}
    for rank, row in enumerate(rows):
        modules = row.split("|")[2]
        for path in re.findall(r"`((?:envs|observer)/[\w/]+\.py)`", modules):
            ranks[path] = rank
    return ranks


LAYERS = _layers()
MODULES = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "envs").rglob("*.py"))


def _imports(path: str) -> set[str]:
    """The project modules ``path`` imports (as paths ``envs/x.py``, packages as their
    ``__init__.py``), function-level imports included; ``agents`` and ``train`` by name."""
    tree = ast.parse((ROOT / path).read_text())
    package = Path(path).parent.as_posix().split("/")
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = base + (node.module.split(".") if node.module else [])
            names = [".".join(module + [alias.name]) for alias in node.names]
        else:
            continue
        for name in names:
            parts = name.split(".")
            if parts[0] in ("agents", "train"):
                found.add(parts[0])
            if parts[0] not in ("envs", "observer"):
                continue
            for k in range(len(parts), 0, -1):  # the longest prefix that is a module
                for candidate in ("/".join(parts[:k]) + ".py",
                                  "/".join(parts[:k]) + "/__init__.py"):
                    if (ROOT / candidate).is_file():
                        found.add(candidate)
                        break
                else:
                    continue
                break
    found.discard(path)
    return found


def test_every_envs_module_has_a_layer():
    assert [m for m in MODULES if m not in LAYERS] == []
    assert LAYERS["envs/config.py"] < LAYERS["envs/batch.py"]  # the table was read


@pytest.mark.parametrize("module", MODULES)
def test_a_module_imports_only_its_own_layer_and_the_ones_below(module):
    imported = _imports(module)
    assert not imported & {"agents", "train"}, f"{module} imports {imported & {'agents', 'train'}}"
    above = sorted(m for m in imported if m in LAYERS and LAYERS[m] > LAYERS[module])
    assert above == [], f"{module} imports {above}, of a layer above its own"


def test_the_config_does_not_import_the_episode_layer_or_the_compiled_period():
    imported = _imports("envs/config.py")
    assert "envs/control_period.py" not in imported and "envs/batch.py" not in imported
    assert "envs/observation.py" in imported  # the observation modes it validates


def _private_uses(path: str) -> list[str]:
    """``obj._name`` in ``path`` where ``obj`` is not ``self`` (dunders aside), with the
    line: another object's private attribute, read or written."""
    tree = ast.parse((ROOT / path).read_text())
    return [f"{ast.unparse(node)} (line {node.lineno})" for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and node.attr.startswith("_")
            and not node.attr.startswith("__")
            and not (isinstance(node.value, ast.Name) and node.value.id == "self")]


def test_the_mixed_vec_env_touches_only_public_names_of_its_groups():
    assert _private_uses("agents/mixed_vec_env.py") == []
    # the check sees them: end_of_period works on the envs of its own module
    assert "env._batch (line" in " ".join(_private_uses("agents/sb3_vec_env.py"))
