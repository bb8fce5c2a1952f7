"""Import layering: the bundled vehicle (sitl_mock) imports nothing from the app (offboard); the app imports the
mock only where it starts the bundled vehicle; the neutral package (flightdata) imports neither.

A frame or sign error shared by the app and the mock would cancel out in every test, so they must not share code.
Scans every module's AST (function-level imports included)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# the modules of offboard allowed to import sitl_mock: they start the bundled vehicle
STARTS_THE_MOCK = {"offboard/runtime/mock.py", "offboard/sim.py"}


def imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def modules(pkg: str):
    return sorted((ROOT / pkg).rglob("*.py"))


def rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


def test_the_scan_sees_imports():
    # guard against a scan that finds nothing (and so can never fail)
    assert "flightdata" in imported_packages(ROOT / "sitl_mock" / "plant.py")
    assert "sitl_mock" in imported_packages(ROOT / "offboard" / "runtime" / "mock.py")


@pytest.mark.parametrize("path", modules("sitl_mock"), ids=rel)
def test_mock_does_not_import_the_app(path):
    assert "offboard" not in imported_packages(path), f"{rel(path)} imports offboard"


@pytest.mark.parametrize("path", modules("flightdata"), ids=rel)
def test_neutral_package_imports_neither(path):
    bad = imported_packages(path) & {"offboard", "sitl_mock"}
    assert not bad, f"{rel(path)} imports {bad}"


def test_app_imports_the_mock_only_where_it_starts_it():
    offenders = [rel(p) for p in modules("offboard")
                 if "sitl_mock" in imported_packages(p) and rel(p) not in STARTS_THE_MOCK]
    assert not offenders, f"these offboard modules import sitl_mock: {offenders}"
