"""The ``tapbed`` command line itself: lazy sub-commands, version, and the house's direction."""

import argparse
import ast
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from tapbed.cli import COMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "numba", "cv2", "pymunk", "matplotlib", "pandas", "scipy", "acquisition",
         "imaging", "sim", "compare", "tapbed.commands")


def loaded_after(code):
    """The heavy modules a fresh interpreter has loaded after running ``code``."""
    probe = (f"import sys\n{code}\n"
             f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r} "
             f"or m.startswith('tapbed.commands')))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True, cwd=ROOT)
    return done.stdout.strip().splitlines()


@pytest.mark.parametrize("flag", ["--help", "--version"])
def test_help_and_version_load_no_command(flag):
    code = ("from tapbed.cli import main\n"
            f"assert main([{flag!r}]) == 0")
    assert loaded_after(code)[-1] == "[]"


def test_help_lists_every_command_with_its_line(capsys):
    assert main(["--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for name, (_, summary) in COMMANDS.items():
        assert f"{name} {' '.join(summary.split())}" in out


def test_a_command_loads_only_its_own_module():
    loaded = loaded_after("from tapbed.cli import parse_args\nparse_args('sweep', 'x.toml', "
                          "'-o', 'out')")[-1]
    assert "'tapbed.commands.sweep'" in loaded and "'tapbed.commands.process'" not in loaded
    assert "'cv2'" not in loaded and "'pymunk'" not in loaded


@pytest.mark.parametrize("name", list(COMMANDS))
def test_the_table_and_the_command_agree(name):
    # --help shows the table's line; the command's own sub-parser must say the same.
    parser = build_parser(name)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    assert helps[name] == COMMANDS[name][1]


def test_version_comes_from_the_installed_metadata(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--version"])
    assert capsys.readouterr().out.strip() == f"tapbed {version('tapbed')}"


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_crosscheck_loads_pymunk_only_when_it_runs():
    loaded = loaded_after("import tapbed.commands.crosscheck")[-1]
    assert "'pymunk'" not in loaded


def module_imports(package):
    """Every absolute module each module of ``package`` imports: {module path: {dotted names}}."""
    found = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module)
        found[path.relative_to(ROOT).as_posix()] = names
    return found


def imported(package):
    """Every top-level package each module of ``package`` imports: {module path: {names}}."""
    return {path: {n.split(".")[0] for n in names}
            for path, names in module_imports(package).items()}


@pytest.mark.parametrize(("package", "forbidden"), [
    ("acquisition", {"imaging", "sim", "compare", "tapbed"}),
    ("imaging", {"sim", "compare", "tapbed"}),
    ("sim", {"imaging", "compare", "tapbed"}),
    ("compare", {"imaging", "sim", "tapbed"}),
])
def test_no_package_imports_one_above_it(package, forbidden):
    # DESIGN section 1: acquisition is the ground floor, sim and imaging stand
    # on it and not on each other, and nothing imports the command line.
    wrong = {path: sorted(names & forbidden) for path, names in imported(package).items()
             if names & forbidden}
    assert wrong == {}
    # The scan must see imports at all: it would pass vacuously otherwise.
    assert any("acquisition" in names for names in imported("sim").values())


def private_imports(package):
    """Private modules of other packages that ``package`` imports: {module path: {names}}."""
    found = {}
    for path, names in module_imports(package).items():
        foreign = {n for n in names if n.split(".")[0] in PACKAGES and n.split(".")[0] != package
                   and any(part.startswith("_") for part in n.split(".")[1:])}
        if foreign:
            found[path] = foreign
    return found


PACKAGES = ("acquisition", "imaging", "sim", "compare", "tapbed")


@pytest.mark.parametrize("package", PACKAGES)
def test_no_package_imports_another_ones_private_modules(package):
    # What one package needs from another is in that package's __init__ and
    # __all__; its underscored modules may change without notice.
    assert private_imports(package) == {}


def test_the_private_import_scan_catches_one(tmp_path, monkeypatch):
    pkg = tmp_path / "sim"
    pkg.mkdir()
    (pkg / "mod.py").write_text("from acquisition._io import atomic_path\nfrom sim._x import y\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert private_imports("sim") == {"sim/mod.py": {"acquisition._io"}}


def test_the_import_scan_catches_an_upward_import(tmp_path, monkeypatch):
    # The helper's failing case: a module that imports tapbed is reported.
    pkg = tmp_path / "fake"
    pkg.mkdir()
    (pkg / "mod.py").write_text("def f():\n    from tapbed import __version__\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert imported("fake") == {"fake/mod.py": {"tapbed"}}
