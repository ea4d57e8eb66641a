"""Lesson 00 says how many notebooks the course has (issue 29: "ten lessons" once stood
where there were fourteen): the words in its first cell are the count of the notebooks."""
from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORDS = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
         "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen",
         "eighteen", "nineteen", "twenty"]


def test_lesson_00_counts_the_notebooks():
    n = len(list((ROOT / "lessons").glob("[0-9][0-9]*_*.ipynb")))
    text = "".join(json.loads((ROOT / "lessons" / "00_problem.ipynb").read_text())
                   ["cells"][0]["source"])
    over = re.search(r"Over (\w+) notebooks", text)
    other = re.search(r"The other (\w+) open the box", text)
    assert over and other, text[:400]
    assert (WORDS.index(over.group(1)), WORDS.index(other.group(1))) == (n, n - 1)
