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


ARRAYS = (
    GOOD
    + """
[[arrays]]
name = "A"
shape = [2, 3]
causality = "parameter"
variability = "fixed"
start = 0.5

[[arrays]]
name = "v"
shape = [3]
causality = "parameter"
variability = "fixed"
start = [1.0, 2.0, 3.0]

[[arrays]]
name = "x"
shape = [2]
causality = "local"
variability = "discrete"
"""
)


def test_arrays_expand_to_structured_contiguous_row_major_names(tmp_path):
    spec = load_spec(write(tmp_path, ARRAYS))
    names = [v.name for v in spec.variables]
    assert names[3:] == [
        "A[1,1]", "A[1,2]", "A[1,3]", "A[2,1]", "A[2,2]", "A[2,3]",
        "v[1]", "v[2]", "v[3]", "x[1]", "x[2]",
    ]  # fmt: skip
    assert spec.vr("A[2,1]") == 3 + 3 and spec.vr("v[1]") == 9
    assert [spec.variables[spec.vr(f"v[{k}]")].start for k in (1, 2, 3)] == [1.0, 2.0, 3.0]
    assert spec.variables[spec.vr("A[2,3]")].start == 0.5
    assert spec.variables[spec.vr("x[2]")].start is None
    header = vr_header(spec, "{g}")
    for line in ("#define VR_A 3 ", "#define DIM_A_1 2", "#define DIM_A_2 3", "#define N_A 6"):
        assert line in header
    assert "#define VR_v 9 " in header and "#define DIM_v_1 3" in header
    assert '{"A[2,1]", CORE_REAL, CORE_PARAMETER, CORE_FIXED, 0.5,' in header
    root = ET.fromstring(model_description_xml(spec, "{g}"))
    assert root.get("variableNamingConvention") == "structured"
    vrs = {sv.get("name"): int(sv.get("valueReference")) for sv in root.iter("ScalarVariable")}
    assert vrs["A[1,3]"] == 5 and vrs["x[2]"] == 13
    flat = ET.fromstring(model_description_xml(load_spec(write(tmp_path, GOOD)), "{g}"))
    assert flat.get("variableNamingConvention") == "flat"


@pytest.mark.parametrize(
    "edit,message",
    [
        (("shape = [2, 3]", "shape = [2, 0]"), "shape must be a list of positive integers"),
        (("shape = [2, 3]", "shape = 6"), "shape must be a list of positive integers"),
        (("start = [1.0, 2.0, 3.0]", "start = [1.0, 2.0]"), "nested list of shape (3,)"),
        (('name = "A"', 'name = "gain"'), "duplicate name"),
        (('name = "x"\nshape = [2]', 'name = "x"\nshape = [2]\nstart = 0.0'), "no start value"),
    ],
)
def test_bad_array_names_file_and_array(tmp_path, edit, message):
    path = write(tmp_path, ARRAYS.replace(*edit, 1))
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert str(path) in str(err.value) and message in str(err.value)


def with_defaults(tmp_path, text: str):
    (tmp_path / "defaults.toml").write_text(text)
    spec_text = ARRAYS.replace(
        'sources = ["model.c"]', 'sources = ["model.c"]\ndefaults = "defaults.toml"'
    )
    return write(tmp_path, spec_text)


def test_defaults_file_overrides_start_values(tmp_path):
    spec = load_spec(with_defaults(tmp_path, '"gain" = 3.0\n"A[2,3]" = -1.5\n"v[2]" = 7\n'))
    start = {v.name: v.start for v in spec.variables}
    assert (start["gain"], start["A[2,3]"], start["A[1,1]"], start["v[2]"]) == (3.0, -1.5, 0.5, 7.0)
    assert spec.defaults_path == tmp_path / "defaults.toml"
    xml = model_description_xml(spec, "{g}")
    assert 'name="A[2,3]"' in xml and 'start="-1.5"' in xml


@pytest.mark.parametrize(
    "text,message",
    [
        ('"Ac[9,9]" = 1.0\n', "'Ac[9,9]': no such variable"),
        ('"A[3,1]" = 1.0\n', "'A[3,1]': no such variable"),
        ('"out" = 1.0\n', "'out': outputs take no start value"),
        ('"gain" = -1.0\n', "'gain': start -1.0 below min 0.0"),
        ('"gain" = "big"\n', "'gain': must be a finite number"),
        ('"gain" = nan\n', "'gain': must be a finite number"),
    ],
)
def test_bad_defaults_are_a_spec_error_naming_file_and_key(tmp_path, text, message):
    with pytest.raises(SpecError) as err:
        load_spec(with_defaults(tmp_path, text))
    assert str(tmp_path / "defaults.toml") in str(err.value) and message in str(err.value)


def test_missing_defaults_file_is_named(tmp_path):
    path = write(
        tmp_path,
        GOOD.replace('sources = ["model.c"]', 'sources = ["model.c"]\ndefaults = "d.toml"'),
    )
    with pytest.raises(SpecError, match=r"d\.toml not found"):
        load_spec(path)


def test_defaults_change_the_guid(tmp_path):
    spec_path = with_defaults(tmp_path, '"gain" = 3.0\n')
    first = compute_guid(spec_path, [tmp_path / "defaults.toml"])
    (tmp_path / "defaults.toml").write_text('"gain" = 4.0\n')
    assert compute_guid(spec_path, [tmp_path / "defaults.toml"]) != first


VECTORS = (
    GOOD
    + """
[[variables]]
name = "rate"
causality = "input"
variability = "continuous"
unit = "rad/s"
start = 0.0

[[vectors]]
name = "y"
variables = ["rate", "angle"]

[[vectors]]
name = "y_rates"
within = "y"
variables = ["rate"]
"""
)


def test_vectors_and_limits_reach_c_and_python_in_the_listed_order(tmp_path):
    """A vector's order is the spec's, not the value references': C gets VR initialisers and
    positions, Python the same names; c_limits become MIN_/MAX_ macros."""
    text = VECTORS.replace('sources = ["model.c"]', 'sources = ["model.c"]\nc_limits = ["gain"]')
    spec = load_spec(write(tmp_path, text))
    assert spec.vector("y") == ("rate", "angle") and spec.positions("y_rates") == (0,)
    header = vr_header(spec, "{g}")
    assert "#define N_y 2\n#define VRS_y {VR_rate, VR_angle}\n" in header
    assert "#define N_y_rates 1\n#define IN_y_rates {0} /* positions in y */\n" in header
    assert "#define MIN_gain 0.0\n" in header and "MAX_gain" not in header
    with pytest.raises(KeyError, match="Tiny has no vector 'u'"):
        spec.vector("u")
    # a spec without vectors or limits gets no such lines (the ship FMU's header is unchanged)
    assert "[[vectors]]" not in vr_header(load_spec(write(tmp_path, GOOD)), "{g}")


@pytest.mark.parametrize(
    "edit,message",
    [
        (('variables = ["rate", "angle"]', 'variables = ["rate", "nope"]'), "no scalar variable"),
        (('variables = ["rate", "angle"]', 'variables = ["rate", "rate"]'), "listed twice"),
        (('variables = ["rate", "angle"]', "variables = []"), "non-empty list of names"),
        (('name = "y"\n', 'name = "y-1"\n'), "name must be a C identifier"),
        (('within = "y"', 'within = "z"'), "within must name an earlier vector"),
        (('variables = ["rate"]\n', 'variables = ["gain"]\n'), "['gain'] not in vector 'y'"),
        (('within = "y"', 'within = "y"\nsize = 3'), "unknown keys ['size']"),
        (('name = "y_rates"', 'name = "y"'), "duplicate vector name"),
        (
            ('sources = ["model.c"]', 'sources = ["model.c"]\nc_limits = ["angle"]'),
            "'angle' is no scalar variable with a min or max",
        ),
        (('sources = ["model.c"]', 'sources = ["model.c"]\nc_limits = "gain"'), "list of"),
    ],
)
def test_bad_vectors_name_file_and_vector(tmp_path, edit, message):
    path = write(tmp_path, VECTORS.replace(*edit))
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert str(path) in str(err.value) and message in str(err.value), str(err.value)
