"""Packaging: ``spacerobot --version`` and ``python -m spacerobot``, the declared dependency lower bounds, the
sdist's file rules (MANIFEST.in), the licence. Static checks and short subprocesses: no build, no network.

The lower bounds were checked by installing the wheel with ``uv pip install --resolution lowest-direct`` (the
declared requirements passed as direct ones) and running ``spacerobot run``, ``animate``, ``campaign`` (on Dask,
with trajectories) and ``tune``; :data:`MINIMA` keeps the reason for each, so that a bound is not lowered again
below a version the code needs.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest

import spacerobot
from cli_in_process import cli
from spacerobot.cli import EXIT_INVALID

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src")}


def _run(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120)


# -- spacerobot --version, python -m spacerobot -----------------------------------------------------------------
def test_python_m_spacerobot_version_prints_the_package_version() -> None:
    p = _run([sys.executable, "-m", "spacerobot", "--version"])
    assert (p.returncode, p.stdout, p.stderr) == (0, f"spacerobot {spacerobot.__version__}\n", "")


def test_the_console_script_entry_point_prints_the_version() -> None:
    module, _, attr = PYPROJECT["project"]["scripts"]["spacerobot"].partition(":")
    assert (module, attr) == ("spacerobot.cli", "main")  # what cli_in_process calls
    p = cli("--version")
    assert (p.returncode, p.stdout, p.stderr) == (0, f"spacerobot {spacerobot.__version__}\n", "")


def test_the_installed_spacerobot_script_prints_the_version() -> None:
    script = Path(sys.executable).with_name("spacerobot")
    if not script.exists():
        pytest.skip(f"no spacerobot console script next to {sys.executable} (package not installed)")
    p = _run([str(script), "--version"])
    assert (p.returncode, p.stdout, p.stderr) == (0, f"spacerobot {spacerobot.__version__}\n", "")


def test_python_m_spacerobot_is_the_command_line() -> None:
    """The same one-line error and exit status as the console script's main(), and the same help."""
    p = _run([sys.executable, "-m", "spacerobot", "no-such-command"])
    q = cli("no-such-command")
    assert (p.returncode, p.stdout, p.stderr) == (q.returncode, q.stdout, q.stderr)
    assert p.returncode == EXIT_INVALID
    assert p.stderr.startswith("spacerobot: error: No such command") and p.stderr.count("\n") == 1, p.stderr
    h = _run([sys.executable, "-m", "spacerobot", "--help"])
    assert h.returncode == 0 and "--version" in h.stdout and "campaign" in h.stdout, h.stdout + h.stderr


def test_the_version_is_written_once() -> None:
    """pyproject reads the version from spacerobot/_version.py, so the metadata and __version__ cannot differ."""
    assert "version" not in PYPROJECT["project"] and "version" in PYPROJECT["project"]["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "spacerobot._version.__version__"}


# -- dependency lower bounds ------------------------------------------------------------------------------------
#: distribution -> (the least version the code works with, why). The declared bound must be at least this.
MINIMA = {
    "numpy": ("2.0", "np.trapezoid (metrics.py, model/kinematics.py)"),
    "numba": ("0.60", "the first Numba for NumPy 2"),
    "scipy": ("1.13", "the first SciPy built against NumPy 2"),
    "pandas": ("2.2.2", "the first pandas built against NumPy 2"),
    "pyarrow": ("16.0", "the first PyArrow built against NumPy 2"),
    "matplotlib": ("3.9", "the least Matplotlib tested with NumPy 2"),
    "typer": ("0.28", "cli.py catches typer.TyperException (typer's own click); 0.12 fails on 'int | None'"),
    "rich": ("13.8", "typer 0.28 requires it"),
    "pillow": ("9.1", "Image.Quantize and Image.Dither (animation.py's GIF writer); 9.3 has Python 3.11 wheels"),
    "imageio-ffmpeg": ("0.7", "write_frames(fps=Fraction(...)) (animation.py); 0.5 and 0.6 assert a float"),
    "cma": ("3.4", "cma 3.3 fails on NumPy 2 (np.array(copy=False))"),
    "zarr": ("3.0", "the zarr 3 API (campaigns/trajectories.py)"),
    "ruff": ("0.8", "ruff 0.5 reports UP027 on tests that 0.8 and later accept (make test lints)"),
}


def _requirements() -> list:
    from packaging.requirements import Requirement

    project = PYPROJECT["project"]
    lines = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        lines += extra
    return [Requirement(s) for s in lines]


def _lower_bound(req) -> str | None:
    bounds = [s.version for s in req.specifier if s.operator in (">=", "==", "~=")]
    return max(bounds, key=_v) if bounds else None


def _v(s: str):
    from packaging.version import Version

    return Version(s)


def test_every_declared_lower_bound_covers_what_the_code_uses() -> None:
    reqs = _requirements()
    seen = {r.name.lower() for r in reqs}
    assert set(MINIMA) <= seen, f"not declared: {sorted(set(MINIMA) - seen)}"
    low = []
    for r in reqs:
        name = r.name.lower()
        if name in MINIMA:
            least, why = MINIMA[name]
            bound = _lower_bound(r)
            if bound is None or _v(bound) < _v(least):
                low.append(f"{r} (needs >= {least}: {why})")
    assert not low, low


def test_the_lower_bound_check_reports_a_bound_below_the_minimum() -> None:
    from packaging.requirements import Requirement

    assert _v(_lower_bound(Requirement("numpy>=1.26"))) < _v(MINIMA["numpy"][0])  # the old bound
    assert _v(_lower_bound(Requirement("typer>=0.12"))) < _v(MINIMA["typer"][0])
    assert _lower_bound(Requirement("numpy")) is None


def _third_party_imports(files: list[Path]) -> dict[str, set[str]]:
    """Top-level names imported by ``files`` that are neither the standard library nor spacerobot."""
    out: dict[str, set[str]] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                     else [])
            for n in names:
                top = n.split(".")[0]
                if top not in sys.stdlib_module_names and top != "spacerobot":
                    out.setdefault(top, set()).add(f.name)
    return out


def _undeclared(imports: dict[str, set[str]], declared: set[str]) -> list[str]:
    dists = packages_distributions()
    missing = []
    for top, where in sorted(imports.items()):
        names = {d.lower() for d in dists.get(top, [top.replace("_", "-")])}
        if not names & declared:
            missing.append(f"{top} ({', '.join(sorted(where))}) from {sorted(names)}")
    return missing


def _declared() -> set[str]:
    # dask[distributed] declares distributed: its extra is that package
    return {r.name.lower() for r in _requirements()} | {e.lower() for r in _requirements() for e in r.extras}


def test_every_third_party_import_of_the_package_is_declared() -> None:
    """Pillow was imported (animation.py) but not declared: it came only through Matplotlib."""
    imports = _third_party_imports(sorted((ROOT / "src" / "spacerobot").rglob("*.py")))
    assert "PIL" in imports and "numpy" in imports
    assert not _undeclared(imports, _declared())


def test_the_import_check_reports_an_undeclared_package(tmp_path: Path) -> None:
    f = tmp_path / "mod.py"
    f.write_text("import numpy as np\nfrom PIL import Image\nimport json\nfrom . import x\n", encoding="utf-8")
    missing = _undeclared(_third_party_imports([f]), _declared() - {"pillow"})
    assert len(missing) == 1 and missing[0].startswith("PIL (mod.py)"), missing


# -- the sdist's files: MANIFEST.in -----------------------------------------------------------------------------
GENERATED_DIRS = {"__pycache__", ".venv", "results", ".pytest_cache", ".ruff_cache", "build"}
GENERATED_SUFFIXES = (".pyc", ".pyo", ".nbi", ".nbc")


def _kept(root: Path, manifest: str) -> set[str]:
    """The files under ``root`` that ``manifest`` (MANIFEST.in text) keeps, by setuptools' own rules."""
    setuptools_egg_info = pytest.importorskip("setuptools.command.egg_info", reason="needs setuptools")
    fl = setuptools_egg_info.FileList()
    cwd = os.getcwd()
    os.chdir(root)
    try:
        for line in manifest.splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                fl.process_template_line(line)
    finally:
        os.chdir(cwd)
    return {Path(f).as_posix() for f in fl.files}


def _source_files(root: Path, tops: tuple[str, ...]) -> set[str]:
    """The non-generated files of the folders ``tops`` under ``root``."""
    out = set()
    for top in tops:
        for p in (root / top).rglob("*"):
            rel = p.relative_to(root)
            if p.is_file() and not (set(rel.parts[:-1]) & GENERATED_DIRS) and p.suffix not in GENERATED_SUFFIXES:
                out.add(rel.as_posix())
    return out


def _local_test_modules(root: Path) -> set[str]:
    """The files of the modules that tests/*.py import from tests/ or its subfolders (user_controllers, which
    tests put on sys.path), conftest.py included."""
    tests = root / "tests"
    dirs = [tests, *(d for d in tests.iterdir() if d.is_dir())]
    need = {"tests/conftest.py"} if (tests / "conftest.py").exists() else set()
    for f in tests.glob("*.py"):
        need.add(f.relative_to(root).as_posix())
        for top in _third_party_imports([f]):
            for d in dirs:
                for cand in (d / f"{top}.py", d / top / "__init__.py"):
                    if cand.exists():
                        need.add(cand.relative_to(root).as_posix())
    return need


MANIFEST = (ROOT / "MANIFEST.in").read_text(encoding="utf-8")


def test_the_sdist_keeps_every_helper_module_the_tests_import() -> None:
    need = _local_test_modules(ROOT)
    assert {"tests/conftest.py", "tests/cli_in_process.py", "tests/full_planar_model.py", "tests/appendix_a.py",
            "tests/user_controllers/pid.py"} <= need
    assert not need - _kept(ROOT, MANIFEST)


def test_the_sdist_is_the_complete_source_tree_without_generated_files() -> None:
    kept = _kept(ROOT, MANIFEST)
    tree = _source_files(ROOT, ("src", "tests", "docs", "benchmarks", ".ci"))
    assert not tree - kept, sorted(tree - kept)[:20]
    assert {"LICENSE", "README.md", "pyproject.toml", "Makefile"} <= kept
    assert not [f for f in kept if f.endswith(GENERATED_SUFFIXES) or set(f.split("/")[:-1]) & GENERATED_DIRS]


#: what a working tree accumulates: bytecode, Numba's cache (index, data, the package's source list), results, a venv
GENERATED_EXAMPLES = ("tests/__pycache__/helper_b.cpython-311.pyc", "src/p/__pycache__/m.f-1.py311.nbi",
                      "src/p/__pycache__/m.f-1.py311.1.nbc", "src/p/__pycache__/numba-sources.json",
                      "results/metrics.json", "benchmarks/results/x.csv", ".venv/lib/site.py")


def _fabricated_tree(root: Path) -> None:
    files = {
        "tests/conftest.py": "", "tests/test_a.py": "import helper_b\nimport pid\n", "tests/helper_b.py": "",
        "tests/user_controllers/pid.py": "", "tests/results/helper_c.py": "", "docs/a.md": "", "src/p/m.py": "",
        "LICENSE": "", "README.md": "", "pyproject.toml": "", "Makefile": "",
        **dict.fromkeys(GENERATED_EXAMPLES, ""),
    }
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text, encoding="utf-8")


def test_negative_control_a_helper_outside_the_rules_is_reported(tmp_path: Path) -> None:
    _fabricated_tree(tmp_path)
    (tmp_path / "tests" / "test_a.py").write_text("import helper_b\nimport pid\nimport helper_c\n", encoding="utf-8")
    need = _local_test_modules(tmp_path)
    assert "tests/results/helper_c.py" in need  # a helper in a folder the rules prune as generated
    assert need - _kept(tmp_path, MANIFEST) == {"tests/results/helper_c.py"}
    # the rules before this MANIFEST.in (setuptools' defaults for the tests: tests/test*.py): the helpers are lost
    old = _kept(tmp_path, "include tests/test*.py\n")
    assert need - old == {"tests/conftest.py", "tests/helper_b.py", "tests/user_controllers/pid.py",
                          "tests/results/helper_c.py"}


def test_negative_control_generated_files_are_left_out(tmp_path: Path) -> None:
    _fabricated_tree(tmp_path)
    kept = _kept(tmp_path, MANIFEST)
    assert {"tests/conftest.py", "tests/helper_b.py", "tests/user_controllers/pid.py", "docs/a.md", "src/p/m.py",
            "LICENSE", "Makefile"} <= kept
    generated = set(GENERATED_EXAMPLES)
    assert not kept & generated
    assert generated <= _kept(tmp_path, "graft tests\ngraft src\ngraft results\ngraft benchmarks\ngraft .venv\n")


# -- licence and metadata -----------------------------------------------------------------------------------------
def test_the_licence_is_the_mit_text_in_the_sdist_and_the_wheel_metadata() -> None:
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n") and "Copyright (c) 2026 the spacerobot contributors" in text
    assert "THE SOFTWARE IS PROVIDED \"AS IS\", WITHOUT WARRANTY OF ANY KIND" in text
    project = PYPROJECT["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert "LICENSE" in _kept(ROOT, MANIFEST)


def test_the_classifiers() -> None:
    cls = PYPROJECT["project"]["classifiers"]
    assert {"Operating System :: OS Independent", "Programming Language :: Python :: 3.11",
            "Topic :: Scientific/Engineering"} <= set(cls)
    # setuptools >= 77 refuses a License :: classifier next to the SPDX expression (license = "MIT")
    assert not [c for c in cls if c.startswith("License ::")]
    assert PYPROJECT["project"]["requires-python"] == ">=3.11"
