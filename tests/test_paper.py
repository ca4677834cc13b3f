"""The paper's tables agree with each other, and our splits are the grouping they imply."""

import itertools

import numpy as np
import pytest

from experiments.tables.paper import PER_SPLIT, PER_TEST_CONFIG
from tasks.block import layouts as block_layouts
from tasks.franka.hexscrew import SPLIT_SCALES

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first

HEX_SIZES = tuple(PER_TEST_CONFIG["hexscrew"])
PUSH = block_layouts.load("blockpush")


def hexscrew_misfit(small: tuple[str, ...]) -> dict[tuple[str, str], float]:
    """|mean over a group's sizes - Table 2's cell| for every method and test split, with
    `small` as test-small and the other sizes as test-large."""
    large = tuple(size for size in HEX_SIZES if size not in small)
    table = PER_TEST_CONFIG["hexscrew"]
    return {(method, split): abs(np.mean([table[size][method][0] for size in group]) - cell[0])
            for split, group in (("test-small", small), ("test-large", large))
            for method, cell in PER_SPLIT["hexscrew"][split].items()}


def test_hexscrew_splits_are_the_grouping_the_paper_tables_imply():
    ours = tuple(f"x{scale:g}" for scale in SPLIT_SCALES["test-small"])
    assert sorted(ours + tuple(f"x{s:g}" for s in SPLIT_SCALES["test-large"])) == sorted(HEX_SIZES)
    misfit = hexscrew_misfit(ours)
    assert max(misfit.values()) < 0.01, max(misfit.items(), key=lambda kv: kv[1])
    for size in range(1, len(HEX_SIZES)):
        for small in itertools.combinations(HEX_SIZES, size):
            if small != ours:
                assert max(hexscrew_misfit(small).values()) > max(misfit.values()), small


def blockpush_misfit(small: tuple[str, ...]) -> dict[tuple[str, str], float]:
    """|mean over a group's configurations - Table 1's cell| for every Block Push method and
    test split, with `small` as test-small and the other letters as test-large."""
    table = PER_TEST_CONFIG["blockpush"]
    large = tuple(name for name in table if name not in small)
    return {(method, split): abs(np.mean([table[c][method][0] for c in group]) - cell[0])
            for split, group in (("test-small", small), ("test-large", large))
            for method, cell in PER_SPLIT["blockpush"][split].items()}


def test_blockpush_splits_are_the_grouping_table_1_implies():
    """Table 1's Block Push test cells are the appendix table's means over A, C, F, G and
    B, D, E, H (its text names A, C, D, F as the small changes): of every 4 / 4 grouping,
    that one fits best, and our test configurations split the same way."""
    ours = tuple(sorted(n for n, split in zip(PUSH.names, PUSH.splits) if split == "test-small"))
    assert ours == ("A", "C", "F", "G")
    best = max(blockpush_misfit(ours).values())
    assert best < 0.03, best
    assert max(blockpush_misfit(("A", "C", "D", "F")).values()) > 0.15  # the text's grouping
    for small in itertools.combinations(sorted(PER_TEST_CONFIG["blockpush"]), 4):
        if small != ours:
            assert max(blockpush_misfit(small).values()) > best, small


def test_door_test_configurations_average_to_table_2():
    table = PER_TEST_CONFIG["door"]
    for split, group in (("test-small", ("A", "B")), ("test-large", ("C",))):
        for method, cell in PER_SPLIT["door"][split].items():
            assert abs(np.mean([table[c][method][0] for c in group]) - cell[0]) < 0.01, method
