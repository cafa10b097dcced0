"""The README's fault-injection table is backed by tests: every row names at least one test (or "same test", the
row above's), and every test it names exists in the file it names.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'
SECTION = '## Fault injection: inputs that lie'
PLACEHOLDERS = ('time sanity',)  # rows of another change (#16.1), filled in when it lands


def table_rows() -> list[list[str]]:
    text = README.read_text()
    section = text[text.index(SECTION) :]
    section = section[: section.index('\n## ', len(SECTION))]
    rows = [line for line in section.splitlines() if line.startswith('| ') and not line.startswith('|---')]
    return [[cell.strip() for cell in row.strip('|').split(' | ')] for row in rows[1:]]  # without the heading


def named_file(name: str) -> Path:
    """A test file named in the table: a path from the repository root, or a file name found under test/."""
    if (ROOT / name).is_file():
        return ROOT / name
    found = sorted((ROOT / 'test').rglob(Path(name).name))
    assert len(found) == 1, f'{name}: {len(found)} files of that name under test/'
    return found[0]


def test_every_row_of_the_fault_table_names_tests_that_exist():
    rows = table_rows()
    assert len(rows) >= 15
    checked = 0
    for bad_input, _, tests in rows:
        if any(bad_input.startswith(p) for p in PLACEHOLDERS):
            continue
        if tests == 'same test':
            continue
        current = None
        names = []
        for match in re.finditer(r'`([^`]+)`', tests):
            reference = match.group(1)
            file_part, _, function = reference.partition('::')
            if file_part:
                current = named_file(file_part)
            assert current is not None, f'{reference!r} names no file: {bad_input}'
            if function:
                names.append((current, function))
            else:
                names.append((current, None))
        assert names, f'no test named for: {bad_input}'
        for path, function in names:
            source = path.read_text()
            if function is not None:
                assert re.search(rf'^def {function}\(', source, re.MULTILINE), f'{path}: no test {function}'
            else:
                assert re.search(r'^def test_', source, re.MULTILINE), f'{path}: no tests'
            checked += 1
    assert checked >= 20
