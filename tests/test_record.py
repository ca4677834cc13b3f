"""What a run record names its code by (`train.record.code_digest`): the executed source,
so that a commit changing only comments or docstrings keeps a checkpoint resumable."""

import pytest

from train.record import code_digest, executed_source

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
