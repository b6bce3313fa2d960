"""Our modelDescription.xml reader (orchestrator/fmu/modelxml.py) against fmpy's: every attribute of
fmpy's ModelDescription, on the shipped FMUs, on foreign ones (tests/_foreign_fmus.py) and on
descriptions written to use what FMI 2.0 and 3.0 allow; and what it leaves to fmpy."""
from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import fmpy
import pytest

from _description_compare import differences
from _foreign_fmus import as_array, prefixed_sources_fmu, pythonfmu_plant, rewrite_fmu, skidbot
from models import build
from orchestrator.fmu import read_description
from orchestrator.fmu.description import load_description
from orchestrator.fmu.modelxml import Description, Unsupported, parse_description


@pytest.fixture(scope="module")
def shipped():
    build.ensure_built(quiet=True)
    return sorted(p for v in (2, 3) for p in (build.output_dir() / f"{v}.0").glob("*.fmu"))


def _ours_and_fmpys(path: Path):
    with zipfile.ZipFile(path) as zf:
        ours = parse_description(zf.read("modelDescription.xml"), str(path))
    return ours, fmpy.read_model_description(str(path), validate=False)


def _build_configurations(md):
    return [(b.modelIdentifier, [(s.language, s.sourceFiles, s.includeDirectories,
                                  [(d.name, d.value) for d in s.preprocessorDefinitions]) for s in b.sourceFileSets])
            for b in md.buildConfigurations]


def test_shipped_fmus_read_as_fmpy_reads_them(shipped):
    assert {p.stem for p in shipped} >= {"Unicycle", "KinematicLag", "LVCA"} and len(shipped) >= 6
    for path in shipped:
        ours, theirs = _ours_and_fmpys(path)
        assert differences(ours, theirs) == [], path
        assert _build_configurations(ours) == _build_configurations(theirs), path
        assert isinstance(load_description(path), Description)


def test_foreign_fmus_read_as_fmpy_reads_them(tmp_path, shipped):
    lag3 = build.fmu_path("KinematicLag", 3)
    for path in (skidbot(tmp_path / "SkidBot.fmu"),
                 rewrite_fmu(lag3, tmp_path / "arrays.fmu", as_array("pos_x", 3)),
                 rewrite_fmu(build.fmu_path("Unicycle", 2), tmp_path / "plain.fmu",
                             lambda xml: xml.replace('unit="m/s"', "")),
                 prefixed_sources_fmu(lag3, tmp_path / "sources.fmu"),  # FMI 3 build description
                 pythonfmu_plant(tmp_path / "py")):  # another tool's description
        ours, theirs = _ours_and_fmpys(path)
        assert differences(ours, theirs) == [], path
        assert _build_configurations(ours) == _build_configurations(theirs), path
    ours, _ = _ours_and_fmpys(tmp_path / "arrays.fmu")
    assert next(v for v in ours.modelVariables if v.name == "pos_x").shape == (3,)


_FMI2 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" fmiVersion="2.0"
  modelName="Rich" guid="{abc}" description="a &lt;rich&gt; one" author="me" version="1" generationTool="hand"
  variableNamingConvention="structured" numberOfEventIndicators="2">
  <ModelExchange modelIdentifier="Rich" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="true"><SourceFiles><File name="a.c"/><File name="b.c"/></SourceFiles></ModelExchange>
  <CoSimulation modelIdentifier="Rich" canHandleVariableCommunicationStepSize="1"
    maxOutputDerivativeOrder="2" canBeInstantiatedOnlyOncePerProcess="false"/>
  <UnitDefinitions>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/>
      <DisplayUnit name="mph" factor="0.621371" offset="0"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="1"/>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Speed"><Real quantity="Velocity" unit="km/h" min="-10" max="10" relativeQuantity="true"/></SimpleType>
    <SimpleType name="Mode" description="modes"><Enumeration><Item name="off" value="0"/>
      <Item name="on" value="1" description="running"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <LogCategories><Category name="logAll" description="everything"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" tolerance="1e-6" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="v" valueReference="1" causality="output" description="speed, &quot;forward&quot;"
      initial="exact"><Real declaredType="Speed" start="0.5" nominal="2" unbounded="true"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="2" causality="local"><Real derivative="4"/></ScalarVariable>
    <ScalarVariable name="u"
       valueReference="3"
       causality="input"><Real start="1" unit="km/h" displayUnit="mph"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="4" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="5" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="6" causality="parameter" variability="tunable"><Integer start="3" min="0" max="9"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="7" causality="output" variability="discrete"><Boolean/></ScalarVariable>
    <ScalarVariable name="label" valueReference="8" causality="parameter" variability="fixed"><String start="hi"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="9" causality="local" variability="constant"><Real start="2" unit="degC"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="4 6" dependenciesKind="dependent fixed"/><Unknown index="5"/>
      <Unknown index="8" dependencies=""/></Outputs>
    <Derivatives><Unknown index="3" dependencies="2"/></Derivatives>
    <InitialUnknowns><Unknown index="2" dependencies="7"/><Unknown index="3"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

_FMI3 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Rich3" instantiationToken="{def}" generationTool="hand"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="Rich3" canGetAndSetFMUState="true" needsCompletedIntegratorStep="true"/>
  <CoSimulation modelIdentifier="Rich3" canHandleVariableCommunicationStepSize="true" fixedInternalStepSize="0.001"
    canSerializeFMUState="true" hasEventMode="true" maxOutputDerivativeOrder="1"
    providesIntermediateUpdate="false" recommendedIntermediateInputSmoothness="1"/>
  <ScheduledExecution modelIdentifier="Rich3"/>
  <UnitDefinitions><Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit></UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Angle" unit="rad" quantity="Angle" nominal="1" unbounded="false"/>
    <EnumerationType name="Gear"><Item name="low" value="1"/><Item name="high" value="2"/></EnumerationType>
    <ClockType name="Tick"/>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="theta" valueReference="2" causality="output" declaredType="Angle">
      <Dimension valueReference="1"/>
      <Alias name="heading" description="the same" displayUnit="deg"/>
      <Alias name="psi"/>
    </Float64>
    <Float64 name="der(theta)" valueReference="3" causality="local" derivative="2"><Dimension start="3"/></Float64>
    <Float32 name="gain" valueReference="4" causality="parameter" start="1.5" min="0"/>
    <Int32 name="count" valueReference="5" causality="output"/>
    <Enumeration name="gear" valueReference="6" causality="input" declaredType="Gear" start="1"/>
    <Boolean name="on" valueReference="7" causality="input" start="true"/>
    <String name="label" valueReference="8" causality="parameter" variability="fixed"><Start value="hey"/></String>
    <Binary name="blob" valueReference="9" causality="parameter" variability="fixed"><Start value="00ff"/></Binary>
    <Clock name="tick" valueReference="10" causality="input" intervalVariability="constant" intervalDecimal="0.1"/>
    <Float64 name="clocked" valueReference="11" causality="output" variability="discrete" clocks="10"/>
    <Float64 name="z" valueReference="12" causality="local" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="3 4" dependenciesKind="dependent constant"/>
    <Output valueReference="5"/>
    <Output valueReference="11" dependencies=""/>
    <ContinuousStateDerivative valueReference="3"/>
    <InitialUnknown valueReference="2" dependencies="4"/>
    <EventIndicator valueReference="12"/>
  </ModelStructure>
</fmiModelDescription>
"""


@pytest.mark.parametrize("text", [_FMI2, _FMI3], ids=["fmi2", "fmi3"])
def test_what_fmi_allows_reads_as_fmpy_reads_it(tmp_path, text):
    """Units, display units, type definitions, enumerations, every variable type, aliases,
    dimensions, clocks, derivatives, dependencies, multi-line tags (sourceline), entities."""
    path = tmp_path / "modelDescription.xml"
    path.write_text(text, encoding="utf-8")
    ours = parse_description(text.encode())
    theirs = fmpy.read_model_description(str(path), validate=False)
    assert differences(ours, theirs) == []
    assert len(ours.modelVariables) == len(theirs.modelVariables) >= 10


def test_a_pickled_description_is_the_same(shipped):
    """An isolated plant's worker gets the description pickled."""
    path = build.fmu_path("Unicycle", 2)
    ours, theirs = _ours_and_fmpys(path)
    again = pickle.loads(pickle.dumps(ours))
    assert differences(again, theirs) == []
    assert _build_configurations(again) == _build_configurations(theirs)


@pytest.mark.parametrize("edit", [
    lambda xml: xml.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'),          # FMI 1.0: fmpy's
    lambda xml: xml.replace('declaredType="Speed"', 'declaredType="Nope"'),  # fmpy refuses
    lambda xml: xml.replace("<ModelVariables>", "<ModelVariables><Broken"),  # not well formed
    lambda xml: xml.replace('<Real quantity="Velocity"', '<Real size="3" quantity="Velocity"'),  # fmpy refuses
    lambda xml: xml.replace("<fmiModelDescription ", '<fmiModelDescription xmlns="urn:x" '),  # a namespace
])
def test_what_ours_leaves_to_fmpy_gives_fmpys_answer(tmp_path, edit):
    """A description ours does not read is fmpy's to read or refuse: the same result, the
    same problem message."""
    text = edit(_FMI2)
    fmu = tmp_path / "x.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", text)
    with pytest.raises(Unsupported):
        parse_description(text.encode())
    md, problems = read_description(fmu)
    try:
        want = fmpy.read_model_description(str(fmu), validate=False)
    except Exception as exc:
        assert md is None and problems == [f"{str(fmu)!r} has no readable modelDescription.xml ({exc}); export it again"]
    else:
        assert problems == [] and type(md) is type(want) and md.fmiVersion == want.fmiVersion


@pytest.mark.parametrize("build_xml", ['<fmiBuildDescription fmiVersion="2.0"/>', "<fmiBuildDescription",
                                       '<fmiBuildDescription fmiVersion="3.0"><BuildConfiguration '
                                       'modelIdentifier="KinematicLag"/></fmiBuildDescription>'])
def test_an_fmi3_build_description_is_checked_as_fmpy_does(tmp_path, shipped, build_xml):
    """fmpy reads an FMI 3 FMU's build description with its model description and refuses one
    of another version or not well formed: so does read_description, with fmpy's message."""
    fmu = rewrite_fmu(build.fmu_path("KinematicLag", 3), tmp_path / "b.fmu",
                      members=lambda name, data: build_xml.encode() if name == "sources/buildDescription.xml" else data)
    md, problems = read_description(fmu)
    try:
        want = fmpy.read_model_description(str(fmu), validate=False)
    except Exception as exc:
        assert md is None and problems == [f"{str(fmu)!r} has no readable modelDescription.xml ({exc}); export it again"]
    else:
        assert problems == [] and isinstance(md, Description)
        assert differences(md, want) == [] and _build_configurations(md) == _build_configurations(want)
