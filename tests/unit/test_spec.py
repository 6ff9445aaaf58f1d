"""fmus/spec.py: one spec, two generated artefacts, and clear errors for bad specs."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import pytest

from fmus.build import model_dirs
from fmus.spec import SpecError, compute_guid, load_spec, model_description_xml, vr_header

GOOD = """
[model]
name = "Tiny"
description = "t"
sources = ["model.c"]

[[variables]]
name = "angle"
causality = "input"
variability = "continuous"
unit = "rad"
start = 0.0

[[variables]]
name = "gain"
causality = "parameter"
variability = "tunable"
start = 2.0
min = 0.0

[[variables]]
name = "out"
causality = "output"
variability = "continuous"
unit = "N"
"""


def write(tmp_path, text):
    path = tmp_path / "variables.toml"
    path.write_text(text)
    return path


def test_generated_xml_and_header_agree(tmp_path):
    spec = load_spec(write(tmp_path, GOOD))
    xml = model_description_xml(spec, "{g}")
    header = vr_header(spec, "{g}")
    root = ET.fromstring(xml)
    vrs = {sv.get("name"): sv.get("valueReference") for sv in root.iter("ScalarVariable")}
    assert (
        vrs
        == dict(re.findall(r"#define VR_(\w+) (\d+)", header))
        == {"angle": "0", "gain": "1", "out": "2"}
    )
    unit = root.find("UnitDefinitions/Unit[@name='rad']")
    assert unit.find("DisplayUnit").get("name") == "deg"
    real = root.find("ModelVariables/ScalarVariable[@name='angle']/Real")
    assert real.get("displayUnit") == "deg"
    out = root.find("ModelStructure/Outputs/Unknown")
    assert (out.get("index"), out.get("dependencies")) == ("3", "1")  # 1-based positions
    assert root.find("ModelStructure/InitialUnknowns/Unknown").get("index") == "3"
    assert root.find("ModelVariables/ScalarVariable[@name='out']").get("initial") == "calculated"


@pytest.mark.parametrize(
    "edit,message",
    [
        (('unit = "N"', 'unit = "furlong"'), "unit 'furlong' unknown"),
        (('name = "gain"', 'name = "angle"'), "duplicate name"),
        (("start = 2.0", ""), "a parameter needs a start value"),
        (('variability = "tunable"', 'variability = "continuous"'), "variability of a parameter"),
        (("min = 0.0", "min = 5.0"), "start 2.0 below min 5.0"),
        (('causality = "output"', 'causality = "sideways"'), "causality must be one of"),
        (('name = "out"', 'name = "out"\nstart = 1.0'), "outputs are calculated"),
        (('name = "gain"', 'name = "gain"\ncolour = "red"'), "unknown keys ['colour']"),
    ],
)
def test_bad_spec_names_file_and_variable(tmp_path, edit, message):
    path = write(tmp_path, GOOD.replace(*edit, 1))
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert str(path) in str(err.value)
    assert message in str(err.value)


def test_guid_follows_sources(tmp_path):
    spec_path = write(tmp_path, GOOD)
    src = tmp_path / "model.c"
    src.write_text("int x;\n")
    first = compute_guid(spec_path, [src])
    assert compute_guid(spec_path, [src]) == first
    src.write_text("int y;\n")
    assert compute_guid(spec_path, [src]) != first


@pytest.mark.parametrize("model_dir", model_dirs(), ids=lambda p: p.name)
def test_shipped_specs_load(model_dir):
    spec = load_spec(model_dir / "variables.toml")
    assert spec.by_causality("output")
    for var in spec.variables:
        if var.unit == "rad":
            assert var.display_unit == "deg"
