"""No production function over MAX_FUNCTION_LINES lines and no production module over MAX_MODULE_LINES (issue 22).

A size is the ast node's end_lineno - lineno + 1, docstring included (a decorator's lines are not counted).
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PRODUCTION_PACKAGES = ('fpr_control/fpr_control', 'fpr_sim/fpr_sim', 'fpr_bringup/fpr_bringup')
MAX_FUNCTION_LINES = 60
MAX_MODULE_LINES = 600


def size_violations(path: Path, name: str) -> list[str]:
    """'<name>: ... (N lines)' for the module `path` if it is too long and for each function in it that is."""
    text = path.read_text()
    module_lines = len(text.splitlines())
    found = [f'{name}: module of {module_lines} lines'] if module_lines > MAX_MODULE_LINES else []
    for node in ast.walk(ast.parse(text, str(path))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = node.end_lineno - node.lineno + 1
            if lines > MAX_FUNCTION_LINES:
                found.append(f'{name}:{node.lineno}: {node.name} of {lines} lines')
    return found


def production_modules():
    for package in PRODUCTION_PACKAGES:
        for path in sorted((ROOT / package).rglob('*.py')):
            if '__pycache__' not in path.parts:
                yield path, path.relative_to(ROOT).as_posix()


def test_no_production_function_or_module_is_too_long():
    violations = [line for path, name in production_modules() for line in size_violations(path, name)]
    print('\n'.join(violations))
    assert not violations, (f'over {MAX_FUNCTION_LINES} lines per function or {MAX_MODULE_LINES} per module:\n'
                            + '\n'.join(violations))


def test_the_scanner_finds_a_long_function_and_a_long_module(tmp_path):
    fitting = tmp_path / 'fitting.py'
    fitting.write_text('def fits():\n' + '    x = 0\n' * (MAX_FUNCTION_LINES - 1))   # exactly at the limit
    assert size_violations(fitting, 'fitting.py') == []
    long = tmp_path / 'long.py'
    method = '    async def too_long(self):\n' + '        x = 0\n' * MAX_FUNCTION_LINES
    long.write_text('class Holder:\n' + method + '\n' * (MAX_MODULE_LINES - MAX_FUNCTION_LINES))
    assert size_violations(long, 'long.py') == [f'long.py: module of {MAX_MODULE_LINES + 2} lines',
                                                f'long.py:2: too_long of {MAX_FUNCTION_LINES + 1} lines']
