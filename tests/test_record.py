"""What a run record names its code by: the executed source (`train.record.code_digest`),
so that a commit changing only comments or docstrings keeps a checkpoint resumable, and
the commit (`tree_revision`), dirty where code changed and not where records landed."""

import subprocess

import pytest

from train.record import code_digest, executed_source, tree_revision

pytestmark = pytest.mark.smoke

SOURCE = '''"""A module."""
import math  # why


def f(x):
    """Twice x, plus one —
    as the paper's eq. 3 says."""
    label = "kept: not a docstring"  # trailing comment
    return 2 * x + 1


class C:
    \'\'\'A class.\'\'\'
    y = f"{math.pi:.2f}"
'''


def test_comments_and_docstrings_do_not_count_but_code_and_strings_do():
    reworded = (SOURCE.replace("A module.", "Another text entirely.")
                .replace("# why", "# because").replace("as the paper's", "see"))
    assert executed_source(reworded) == executed_source(SOURCE)
    assert executed_source(SOURCE.replace("2 * x + 1", "2 * x + 2")) != executed_source(SOURCE)
    assert executed_source(SOURCE.replace("kept:", "kept;")) != executed_source(SOURCE)
    executed = executed_source(SOURCE)
    assert executed.splitlines() == ["import math", "def f(x):",
                                     '    label = "kept: not a docstring"',
                                     "    return 2 * x + 1", "class C:",
                                     '    y = f"{math.pi:.2f}"']
    assert executed_source(SOURCE.replace("plus one —\n", "plus one\n\n\n")) == executed


def test_the_code_digest_is_the_same_within_a_process():
    assert code_digest() == code_digest() and len(code_digest()) == 64


def test_a_tree_is_dirty_where_code_changed_not_where_records_landed(tmp_path):
    git = lambda *args: subprocess.run(["git", *args], cwd=tmp_path, check=True,
                                       capture_output=True, text=True).stdout.strip()
    git("init", "-q")
    (tmp_path / "experiments" / "results").mkdir(parents=True)
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "experiments" / "results" / "record.json").write_text("{}\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "start")
    head = git("rev-parse", "HEAD")
    assert tree_revision(tmp_path) == head
    (tmp_path / "experiments" / "results" / "record.json").write_text('{"success": 1}\n')
    assert tree_revision(tmp_path) == head  # a record landed: the code is the commit's
    (tmp_path / "code.py").write_text("x = 2\n")
    assert tree_revision(tmp_path) == head + "+dirty"
    assert tree_revision(tmp_path / "experiments" / "results") == head + "+dirty"  # any cwd
