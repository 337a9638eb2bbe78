"""The one-way layering of docs/architecture.md, checked by the import-linter contract in
pyproject.toml: the package as it is keeps it, and a planted back-import breaks it (so the
contract can fail)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(root: Path) -> subprocess.CompletedProcess:
    """lint-imports on the package under ``root`` (found first on PYTHONPATH), with the contract
    of this repository's pyproject.toml."""
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run([str(LINT), "--config", str(root / "pyproject.toml"), "--no-cache"],
                          cwd=root, env=env, capture_output=True, text=True, timeout=300)


def _copy(tmp_path: Path) -> Path:
    dst = tmp_path / "repo"
    shutil.copytree(ROOT / "beltid", dst / "beltid",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


@pytest.fixture(scope="module")
def layers():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    (contract,) = [c for c in cfg["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    return contract["layers"]


def test_contract_names_every_subpackage(layers):
    """Every top-level module or package of beltid sits in a layer (a new package must be placed)."""
    named = {m.strip() for layer in layers for m in layer.split("|")}
    present = {f"beltid.{p.stem if p.is_file() else p.name}" for p in (ROOT / "beltid").iterdir()
               if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").exists()}
    assert present - named == set(), f"modules in no layer: {sorted(present - named)}"


def test_signal_layer_sits_below_models_and_fits(layers):
    order = [layer.split("|")[0].strip() for layer in layers]
    assert order.index("beltid.signal") > order.index("beltid.ancf") > order.index("beltid.models")
    assert order.index("beltid.models") > order.index("beltid.identify")
    assert order.index("beltid.identify") > order.index("beltid.report")


def test_package_keeps_the_contract(tmp_path):
    res = _lint(_copy(tmp_path))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 kept, 0 broken" in res.stdout


@pytest.mark.parametrize("module, back_import", [
    ("beltid/signal/spectrum.py", "import beltid.identify.span_ei  # planted\n"),
    ("beltid/models/build.py", "from beltid.identify import lsq  # planted\n"),
    ("beltid/report/writers.py", "import beltid.identify.longitudinal  # planted\n"),
])
def test_planted_back_import_breaks_the_contract(tmp_path, module, back_import):
    root = _copy(tmp_path)
    path = root / module
    path.write_text(path.read_text() + "\n" + back_import)
    res = _lint(root)
    assert res.returncode != 0
    assert "BROKEN" in res.stdout
    planted = module.removesuffix(".py").replace("/", ".")
    assert planted in res.stdout, res.stdout
