"""What the docs say about the variables is generated from the table: the variable tables of
controller_fmu_src/README.md (tests/controller/test_fmu3_readme_tables.py) and the counts (variables,
parameters, inputs, outputs, calculated parameters, outputs per type) marked in
controller_fmu_src/README.md, README.md and docs/other-tools.md. The docs are what
`python controller_fmu_src/tools/build_fmu.py --readme` writes (a stale count fails here), and
the counts are those of the built model descriptions."""
from __future__ import annotations

import collections
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.fmus import build_fmu, builder

ROOT = Path(__file__).resolve().parents[2]
FIVE = ("variables", "parameters", "inputs", "outputs", "calculated")


def test_the_docs_with_generated_parts_are_the_three():
    assert builder().docs() == [ROOT / "controller_fmu_src" / "README.md", ROOT / "README.md",
                                ROOT / "docs" / "other-tools.md"]


@pytest.mark.parametrize("doc", ["controller_fmu_src/README.md", "README.md", "docs/other-tools.md"])
def test_generated_parts_of_the_docs_are_current(doc):
    path = ROOT / doc
    assert builder().doc_text(path) == path.read_text(), \
        f"{doc} is stale: run `python controller_fmu_src/tools/build_fmu.py --readme`"


@pytest.mark.parametrize("doc,keys", [
    ("controller_fmu_src/README.md", FIVE), ("README.md", FIVE),
    ("docs/other-tools.md", ("outputs", "outputs_real", "outputs_integer", "outputs_boolean")),
])
def test_the_docs_mark_their_counts(doc, keys):
    gen = builder()._sibling("codegen")
    marked = collections.Counter(m.group(1) for m in gen.COUNT.finditer((ROOT / doc).read_text()))
    assert set(keys) <= set(marked), (doc, marked)


@pytest.mark.parametrize("version", [2, 3])
def test_the_counts_are_those_of_the_model_descriptions(version):
    gen = builder()._sibling("codegen")
    numbers = gen.counts(builder().table())
    md = read_model_description(str(build_fmu(fmi_version=version)))
    ours = [v for v in md.modelVariables if v.causality != "independent"]      # FMI 3's time
    by = collections.Counter(v.causality for v in ours)
    types = collections.Counter(v.type for v in ours if v.causality == "output")
    assert numbers == {"variables": len(ours), "parameters": by["parameter"], "inputs": by["input"],
                       "outputs": by["output"], "calculated": by["calculatedParameter"],
                       "outputs_real": types["Real"] + types["Float64"],
                       "outputs_integer": types["Integer"] + types["Int32"], "outputs_boolean": types["Boolean"]}
    assert numbers["variables"] == sum(numbers[k] for k in FIVE[1:])


def test_a_stale_count_is_rewritten_and_an_unknown_one_refused():
    gen = builder()._sibling("codegen")
    numbers = gen.counts(builder().table())
    stale = "the FMU's <!-- n:variables -->140<!-- /n --> variables, <!-- n:outputs -->32<!-- /n --> outputs"
    assert gen.replace_counts(stale, numbers) == \
        f"the FMU's <!-- n:variables -->{numbers['variables']}<!-- /n --> variables, " \
        f"<!-- n:outputs -->{numbers['outputs']}<!-- /n --> outputs"
    with pytest.raises(ValueError, match="unknown count <!-- n:states -->"):
        gen.replace_counts("<!-- n:states -->3<!-- /n -->", numbers)
