"""The examples of docs/language.md: each ```hhv block loads, and each example of the
diagnostic-code table triggers its code."""

import re
from pathlib import Path

import pytest

from hhv.errors import SpecError
from hhv.lang.loader import load

DOC = (Path(__file__).resolve().parents[1] / "docs" / "language.md").read_text()
BLOCKS = re.findall(r"```hhv\n(.*?)```", DOC, flags=re.S)
ROWS = re.findall(r"^\| (HHV\d{3}) \| [^|]*(?:\\\|[^|]*)* \| `(.*)`[^`|]*\|\s*$", DOC, flags=re.M)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_block_loads_or_is_rejected_as_it_says(tmp_path, index):
    text = BLOCKS[index]
    if "import" in text:
        pytest.skip("needs the files it imports")
    path = tmp_path / "example.hhv"
    path.write_text(text)
    rejected = re.match(r"// rejected: (HHV\d{3})", text)
    if rejected is None:
        load(path)
        return
    with pytest.raises(SpecError) as info:
        load(path)
    assert rejected.group(1) in {d.code.value for d in info.value.diagnostics}


@pytest.mark.parametrize("code, example", ROWS)
def test_table_example_triggers_its_code(tmp_path, code, example):
    row = DOC.split(f"| {code} |")[1].split("\n")[0]
    if "main.hhv" in row or " with `" in row:
        pytest.skip("needs other files")
    path = tmp_path / "main.hhv"
    path.write_text(example.replace("\\|", "|"))
    with pytest.raises(SpecError) as info:
        load(path)
    assert code in {d.code.value for d in info.value.diagnostics}


def test_every_code_is_in_the_table():
    from hhv.errors import Code

    listed = set(re.findall(r"^\| (HHV\d{3}) \|", DOC, flags=re.M))
    assert listed == {c.value for c in Code}
