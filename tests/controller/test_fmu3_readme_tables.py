"""The variable tables of controller_fmu_src/README.md are the model descriptions' variable lists:
same names in the same order, value references, types, causalities (one table per causality),
units, start values, descriptions and ranges, for the FMI 2 and the FMI 3 description (read from
the built FMUs); and the README is what `build_fmu.py --readme` writes from the table."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
SECTIONS = {"Parameters": "parameter", "Inputs": "input", "Outputs": "output",
            "Calculated parameters": "calculatedParameter"}
TYPE3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def readme_rows() -> list[dict]:
    rows, causality, header = [], None, None
    for line in (SRC / "README.md").read_text().splitlines():
        m = re.match(r"^###\s+(.+?)\s*(\(.*\))?\s*$", line)
        if m:
            causality, header = SECTIONS.get(m.group(1).strip()), None
            continue
        if causality is None or not line.startswith("|"):
            continue
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
        if header is None:
            header = cells
            continue
        if set(line) <= set("|-: "):
            continue
        row = dict(zip(header, cells))
        row["causality"] = causality
        row["name"] = row["name"].strip("`")
        rows.append(row)
    return rows


def xml_rows(fmi3: bool) -> list[dict]:
    from cosim.fmus import build_fmu
    from fmu_helpers import fmu_xml
    root = fmu_xml(build_fmu(fmi_version=3 if fmi3 else 2))
    out = []
    for el in root.find("ModelVariables"):
        if fmi3:
            a = dict(el.attrib, type=el.tag)
        else:
            a = dict(el.attrib, **el[0].attrib, type=TYPE3[el[0].tag])
        if a["causality"] != "independent":
            out.append(a)
    return out


NUMBER = r"-?[\d.]+(?:e-?\d+)?"


def _range(text: str):
    """README range cell -> (min, max) as the XML states them ('> 0' and '>= 0' are both min 0;
    '(0, 5]' and '[0, 5]' both min 0, max 5)."""
    text = text.replace(" ", "")
    if not text:
        return None, None
    m = re.fullmatch(rf">=?({NUMBER})", text)
    if m:
        return float(m.group(1)), None
    m = re.fullmatch(rf"<=({NUMBER})", text)
    if m:
        return None, float(m.group(1))
    m = re.fullmatch(rf"[\[(]({NUMBER}),({NUMBER})\]", text)
    assert m, f"unreadable range {text!r}"
    return float(m.group(1)), float(m.group(2))


def _number(text: str) -> float:
    """A start value as a number; a Boolean's is written true or false."""
    return {"true": 1.0, "false": 0.0}[text] if text in ("true", "false") else float(text)


@pytest.mark.parametrize("fmi3", [False, True], ids=["fmi2", "fmi3"])
def test_readme_tables_equal_the_model_description(fmi3):
    readme, xml = readme_rows(), xml_rows(fmi3)
    assert [r["name"] for r in readme] == [x["name"] for x in xml]
    for r, x in zip(readme, xml):
        name = x["name"]
        assert int(r["VR"]) == int(x["valueReference"]), name
        assert TYPE3[r["type"]] == x["type"], name
        assert r["causality"] == x["causality"], name
        assert r["unit"] == x.get("unit", ""), name
        if "start" in x:
            assert r["start"] != "" and _number(r["start"]) == _number(x["start"]), name
        else:
            assert r["start"] == "", name
        assert r["description"] == x["description"], name
        lo, hi = _range(r.get("range", ""))
        assert lo == (float(x["min"]) if "min" in x else None), name
        assert hi == (float(x["max"]) if "max" in x else None), name


def test_readme_strict_ranges_are_the_setters_strict_ones():
    """'> 0' or '(0, ...]' in the README exactly for the parameters whose min 0 is itself refused."""
    from test_robustness_values import STRICT
    strict = {r["name"] for r in readme_rows()
              if r.get("range", "").replace(" ", "").startswith((">0", "(0,"))}
    assert strict == STRICT


def test_readme_variable_tables_are_generated_from_the_table():
    """The part of README.md between the markers is exactly what `build_fmu.py --readme` writes;
    a stale README (a table row changed, the README not regenerated) fails here."""
    from cosim.fmus import builder
    assert builder().readme_text() == (SRC / "README.md").read_text(), \
        "controller_fmu_src/README.md is stale: run `python controller_fmu_src/tools/build_fmu.py --readme`"
