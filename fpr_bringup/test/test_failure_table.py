"""Every fault class of docs/failure_behaviour.md names tests, and every test it names exists."""
import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "failure_behaviour.md"
_TEST = re.compile(r"^([\w./-]+\.py)::(\w+)$")


def held_by(text: str) -> list[tuple[str, list[str]]]:
    """(fault, ['file::function', ...]) per row of the page's table; ValueError for a row that names no test
    or names one in another form (a bare file, a shorthand), so each named test can be checked."""
    rows = []
    for line in text.splitlines():
        if not line.startswith("|") or line.startswith("|---") or line.startswith("| fault |"):
            continue
        cells = [cell.strip() for cell in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
        fault, tests = cells[0], re.findall(r"`([^`]+)`", cells[-1])
        wrong = [name for name in tests if not _TEST.match(name)]
        if wrong or not tests:
            raise ValueError(f"row '{fault[:60]}' must name its tests as `path/to/test_x.py::test_name`: "
                             f"{wrong or 'none named'}")
        rows.append((fault, tests))
    return rows


def defined_functions(path: Path) -> set[str]:
    """Names of the functions a test file defines (module level and inside classes)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    return {node.name for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}


ROWS = held_by(PAGE.read_text()) if PAGE.is_file() else []
NAMED = sorted({name for _, tests in ROWS for name in tests})


def test_the_table_lists_fault_classes():
    assert PAGE.is_file(), f"{PAGE.relative_to(ROOT)} is missing"
    assert len(ROWS) >= 10, f"the table of {PAGE.relative_to(ROOT)} has {len(ROWS)} rows"


@pytest.mark.parametrize("name", NAMED)
def test_each_named_test_exists(name):
    path, function = _TEST.match(name).groups()
    assert (ROOT / path).is_file(), f"{PAGE.relative_to(ROOT)} names {name}, but {path} does not exist"
    assert function in defined_functions(ROOT / path), (
        f"{PAGE.relative_to(ROOT)} names {name}, but {path} defines no {function}")


@pytest.mark.parametrize("held, words", [
    ("`fpr_control/test/test_lockstep.py`", "must name its tests"),          # a bare file
    ("`entry::test_every_cli_checks_its_options_before_any_work`", "must name its tests"),  # a shorthand
    ("the tests above", "none named"),
])
def test_a_row_that_does_not_name_its_tests_is_refused(held, words):
    table = f"| fault | what happens | held by |\n|---|---|---|\n| a fault \\| with a bar | refused | {held} |\n"
    with pytest.raises(ValueError, match=words):
        held_by(table)


def test_defined_functions_sees_module_and_class_level_tests(tmp_path):
    path = tmp_path / "test_x.py"
    path.write_text("def test_a():\n    pass\n\nclass TestB:\n    def test_c(self):\n        pass\n")
    assert defined_functions(path) == {"test_a", "test_c"}
