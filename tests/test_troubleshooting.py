"""Every case of docs/troubleshooting.md gives exactly the error the page says."""

import os
import re
import warnings

import numpy as np
import pytest

import chainode as cn

PAGE = os.path.join(os.path.dirname(__file__), os.pardir, "docs", "troubleshooting.md")
TEXT = open(PAGE).read()
BLOCK = TEXT[TEXT.index("<!-- cases: begin -->"):TEXT.index("<!-- cases: end -->")]
ROWS = re.findall(r"^\| `(.+?)` \| (\w+): (.+) \|$", BLOCK, flags=re.M)
NS = {"cn": cn, "np": np, "C": cn.Chain(n=10), "Chain": cn.Chain, "simulate": cn.simulate,
      "compare": cn.compare, "load": cn.load}


def test_the_page_lists_at_least_30_cases():
    assert len(ROWS) >= 30


@pytest.mark.parametrize("code, exc, message", ROWS, ids=[r[0] for r in ROWS])
def test_case(code, exc, message):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(Exception) as info:
            eval(code, dict(NS))
    assert type(info.value).__name__ == exc
    assert str(info.value).splitlines()[0] == message
