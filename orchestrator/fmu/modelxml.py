"""Reading an FMU's modelDescription.xml with the standard library (expat), without fmpy's
reader, lxml or attrs, so that loading a scenario and starting a run import neither.

:func:`parse_description` gives a :class:`Description` whose attributes are named, typed and
defaulted as those of fmpy's ``ModelDescription`` (fmpy 0.3, ``read_model_description(...,
validate=False)``), down to its quirks (FMI 3 ``fixedInternalStepSize`` stays a string, a
variable's ``relativeQuantity`` stays None): the rest of the project reads either alike.
``tests/test_modelxml.py`` checks every attribute against fmpy's reading on the shipped FMUs
and on foreign ones.

Only FMI 2.0 and 3.x are read here. Anything else, or anything fmpy reads in another way or
refuses (FMI 1.0, an undefined declaredType, an unknown type attribute, XML that is not well
formed...), raises :class:`Unsupported`; :func:`orchestrator.fmu.description.read_description`
then asks fmpy, which gives its own result or its own error, so nothing is read differently.
"""
from __future__ import annotations

import copy
import math
import re
from xml.parsers import expat


class Unsupported(Exception):
    """A description this reader leaves to fmpy (the reason is the message)."""


# ---- a minimal element tree with line numbers (fmpy's ``sourceline``) ------------------------

class _Element:
    __slots__ = ("tag", "attrib", "children", "sourceline")

    def __init__(self, tag: str, attrib: dict, sourceline: int):
        self.tag, self.attrib, self.children, self.sourceline = tag, attrib, [], sourceline

    def get(self, key, default=None):
        return self.attrib.get(key, default)

    def findall(self, path: str) -> list["_Element"]:
        """The elements at ``path`` ("A/B", "A/*"), as ElementTree's findall."""
        found = [self]
        for step in path.split("/"):
            found = [c for e in found for c in e.children if step == "*" or c.tag == step]
        return found

    def find(self, path: str):
        found = self.findall(path)
        return found[0] if found else None

    def __iter__(self):
        return iter(self.children)


#: a start tag from its ``<`` to its ``>`` (a quoted attribute value may hold a ``>``)
_START_TAG = re.compile(rb"""<[^>"']*(?:(?:"[^"]*"|'[^']*')[^>"']*)*>""")


def _newlines_in_tag(data: bytes, start: int) -> int:
    """The line breaks inside the start tag at byte ``start``: lxml numbers an element by the
    line of its tag's closing ``>``, expat by that of its ``<``."""
    m = _START_TAG.match(data, start)
    return data.count(b"\n", start, m.end()) if m else 0


def _tree(data: bytes) -> _Element:
    parser = expat.ParserCreate()
    stack: list[_Element] = []
    root: list[_Element] = []

    def start(tag, attrs):
        if "xmlns" in attrs:  # a default namespace renames the tags for fmpy (lxml)
            raise Unsupported("a default XML namespace")
        element = _Element(tag, attrs, parser.CurrentLineNumber + _newlines_in_tag(data, parser.CurrentByteIndex))
        (stack[-1].children if stack else root).append(element)
        stack.append(element)

    def end(tag):
        stack.pop()

    parser.StartElementHandler, parser.EndElementHandler = start, end
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise Unsupported(f"not well-formed XML ({exc})") from None
    if not root:
        raise Unsupported("no root element")
    return root[0]


# ---- the objects, as fmpy's model_description names and defaults them ---------------------

class _Record:
    """Attributes set from ``_defaults`` (a dict of name: default, a list default copied)."""

    _defaults: dict = {}
    _lists: tuple = ()

    def __init_subclass__(cls):
        # the plain defaults are class attributes, so that a record costs only what it sets
        for name, default in cls._defaults.items():
            if not isinstance(default, list) and not isinstance(getattr(cls, name, None), property):
                setattr(cls, name, default)
        cls._lists = tuple(n for n, d in cls._defaults.items() if isinstance(d, list))

    def __init__(self, **values):
        for name in self._lists:
            setattr(self, name, [])
        for name, value in values.items():
            if name not in self._defaults:
                raise Unsupported(f"{type(self).__name__} has no field {name!r}")
            setattr(self, name, value)

    def __repr__(self):
        shown = ", ".join(f"{k}={getattr(self, k)!r}" for k in list(self._defaults)[:3])
        return f"{type(self).__name__}({shown})"


class Category(_Record):
    _defaults = dict(name=None, description=None)


class DefaultExperiment(_Record):
    _defaults = dict(startTime=None, stopTime=None, tolerance=None, stepSize=None)


_INTERFACE = dict(modelIdentifier=None, needsExecutionTool=False, canBeInstantiatedOnlyOncePerProcess=False,
                  canGetAndSetFMUstate=False, canSerializeFMUstate=False, providesAdjointDerivatives=False,
                  providesPerElementDependencies=False, canNotUseMemoryManagementFunctions=False,
                  providesDirectionalDerivative=False)


class ModelExchange(_Record):
    _defaults = dict(_INTERFACE, needsCompletedIntegratorStep=False, providesEvaluateDiscreteStates=False,
                     completedIntegratorStepNotNeeded=False)


class CoSimulation(_Record):
    _defaults = dict(_INTERFACE, canHandleVariableCommunicationStepSize=False, fixedInternalStepSize=None,
                     maxOutputDerivativeOrder=0, recommendedIntermediateInputSmoothness=0,
                     canInterpolateInputs=False, providesIntermediateUpdate=False, mightReturnEarlyFromDoStep=False,
                     canReturnEarlyAfterIntermediateUpdate=False, hasEventMode=False,
                     providesEvaluateDiscreteStates=False, canRunAsynchronuously=False)


class ScheduledExecution(_Record):
    _defaults = dict(_INTERFACE)


class Dimension(_Record):
    _defaults = dict(start=None, valueReference=None, variable=None)


class Item(_Record):
    _defaults = dict(name=None, value=None, description=None)


class SimpleType(_Record):
    _defaults = dict(name=None, description=None, type=None, quantity=None, unit=None, displayUnit=None,
                     relativeQuantity=False, min=None, max=None, nominal=None, unbounded=None, items=[])


class DisplayUnit(_Record):
    _defaults = dict(name=None, factor=1.0, offset=0.0)


class Unit(_Record):
    _defaults = dict(name=None, baseUnit=None, displayUnits=[])


class BaseUnit(_Record):
    _defaults = dict(kg=0, m=0, s=0, A=0, K=0, mol=0, cd=0, rad=0, factor=1.0, offset=0.0)


class VariableAlias(_Record):
    _defaults = dict(name=None, description=None, displayUnit=None)


class ModelVariable(_Record):
    _defaults = dict(
        name=None, valueReference=None, type=None, shape=None, description=None, causality=None,
        variability=None, initial=None, canHandleMultipleSetPerTimeInstant=True, intermediateUpdate=False,
        previous=None, clocks=[], declaredType=None, dimensions=[], dimensionValueReferences=[], quantity=None,
        unit=None, displayUnit=None, relativeQuantity=None, min=None, max=None, nominal=None, unbounded=False,
        start=None, derivative=None, reinit=False, sourceline=None, canBeDeactivated=False, priority=None,
        intervalVariability=None, intervalDecimal=None, shiftDecimal=None, supportsFraction=False,
        resolution=None, intervalCounter=None, shiftCounter=0, aliases=[], alias=None, _python_type=None)


class Unknown(_Record):
    _defaults = dict(index=0, variable=None, dependencies=None, dependenciesKind=None, sourceline=0)


class Description(_Record):
    """An FMU's model description, with the attributes of fmpy's ``ModelDescription``."""

    _defaults = dict(
        fmiVersion=None, modelName=None, instantiationToken=None, description=None, author=None, version=None,
        copyright=None, license=None, generationTool=None, generationDateAndTime=None,
        variableNamingConvention="flat", numberOfContinuousStates=0, numberOfEventIndicators=0, logCategories=[],
        defaultExperiment=None, coSimulation=None, modelExchange=None, scheduledExecution=None,
        unitDefinitions=[], typeDefinitions=[], modelVariables=[], outputs=[], derivatives=[],
        clockedStates=[], eventIndicators=[], initialUnknowns=[], _path=None, _build=None)

    @property
    def guid(self):
        return self.instantiationToken

    @guid.setter
    def guid(self, value):
        self.instantiationToken = value

    @property
    def fmiMajorVersion(self) -> int:
        return int(self.fmiVersion.split(".")[0])

    @property
    def modelIdentifier(self) -> str:
        """The model identifier, if all interfaces give the same (as fmpy's)."""
        ids = [i.modelIdentifier for i in (self.modelExchange, self.coSimulation, self.scheduledExecution) if i]
        if not ids:
            raise Exception("Model description does not define any model identifiers.")
        if not all(ids[0] == i for i in ids):
            raise Exception("Model description defines different model identifiers.")
        return ids[0]

    @property
    def buildConfigurations(self) -> list:
        """FMI 2: from the interfaces' <SourceFiles>; FMI 3: sources/buildDescription.xml, read by
        fmpy when first asked for (no run needs it)."""
        if self._build is None:
            from fmpy.model_description import read_build_description

            self._build = read_build_description(self._path, validate=False)
        return self._build


_TRUE = {"true", "1"}


def _copy(element: _Element, obj: _Record, names=None) -> None:
    """fmpy's _copy_attributes: each attribute the element has, converted by the type of the
    object's current value (bool, int, float; else kept as the string)."""
    for name in (obj._defaults if names is None else names):
        if name not in element.attrib:
            continue
        value = element.attrib[name]
        t = type(getattr(obj, name))
        if t is bool:
            value = value in _TRUE
        elif t is int:
            value = int(value)
        elif t is float:
            value = float(value)
        setattr(obj, name, value)


_TYPES = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool, "String": str,
          "Float32": float, "Float64": float, "Int8": int, "UInt8": int, "Int16": int, "UInt16": int,
          "Int32": int, "UInt32": int, "Int64": int, "UInt64": int, "Binary": bytes.fromhex, "Clock": float}
_FMI3_TYPES = {"Float32Type", "Float64Type", "Int8Type", "UInt8Type", "Int16Type", "UInt16Type", "Int32Type",
               "UInt32Type", "Int64Type", "UInt64Type", "BooleanType", "StringType", "BinaryType",
               "EnumerationType"}
_INITIAL = {
    "constant": {"output": "exact", "local": "exact"},
    "fixed": {"structuralParameter": "exact", "parameter": "exact", "calculatedParameter": "calculated",
              "local": "calculated"},
    "tunable": {"structuralParameter": "exact", "parameter": "exact", "calculatedParameter": "calculated",
                "local": "calculated"},
    "discrete": {"input": "exact", "output": "calculated", "local": "calculated"},
    "continuous": {"input": "exact", "output": "calculated", "local": "calculated", "independent": None},
}


def parse_description(data: bytes, path=None, build_description: bytes | None = None) -> Description:
    """The model description in the bytes of a modelDescription.xml (``path``: the FMU, for
    its build description if asked for); raise :class:`Unsupported` for what fmpy must read.

    ``build_description``, the bytes of the FMU's sources/buildDescription.xml if it has one:
    fmpy reads an FMI 3 FMU's at once and refuses the FMU if it is not well formed or not of
    FMI 3.0, so that one is checked here too (and read only when asked for)."""
    root = _tree(data)
    if root.tag != "fmiModelDescription":
        raise Unsupported("not a plain fmiModelDescription")
    version = root.get("fmiVersion")
    fmi2, fmi3 = version == "2.0", version is not None and version.startswith("3.")
    if not (fmi2 or fmi3):
        raise Unsupported(f"FMI version {version!r}")
    if fmi3 and build_description is not None:
        build = _tree(build_description)
        if not (build.get("fmiVersion") or "").startswith("3.0"):
            raise Unsupported(f"a build description of fmiVersion {build.get('fmiVersion')!r}")
    md = Description(_path=path)
    _copy(root, md, ["fmiVersion", "modelName", "description", "author", "version", "copyright", "license",
                     "generationTool", "generationDateAndTime", "variableNamingConvention"])
    md.guid = root.get("instantiationToken" if fmi3 else "guid")
    if root.get("numberOfEventIndicators") is not None:
        md.numberOfEventIndicators = int(root.get("numberOfEventIndicators"))
    if fmi2:
        md.numberOfContinuousStates = len(root.findall("ModelStructure/Derivatives/Unknown"))
    md.logCategories = [Category(name=c.get("name"), description=c.get("description"))
                        for c in root.findall("LogCategories/Category")]
    for d in root.findall("DefaultExperiment"):
        md.defaultExperiment = DefaultExperiment(startTime=d.get("startTime"), stopTime=d.get("stopTime"),
                                                 tolerance=d.get("tolerance"), stepSize=d.get("stepSize"))
    _interfaces(root, md, fmi2)
    if fmi2:
        md._build = _fmi2_build(root)
    for u in root.findall("UnitDefinitions/Unit"):
        unit = Unit(name=u.get("name"))
        for b in u.findall("BaseUnit"):
            unit.baseUnit = BaseUnit()
            _copy(b, unit.baseUnit)
        for d in u.findall("DisplayUnit"):
            display = DisplayUnit(name=d.get("name"))
            _copy(d, display, ["factor", "offset"])
            unit.displayUnits.append(display)
        md.unitDefinitions.append(unit)
    types = _type_definitions(root, md, fmi2)
    _variables(root, md, fmi2, types)
    _structure(root, md, fmi2)
    return md


def _interfaces(root: _Element, md: Description, fmi2: bool) -> None:
    if fmi2:
        for me in root.findall("ModelExchange"):
            md.modelExchange = ModelExchange()
            _copy(me, md.modelExchange, ["modelIdentifier", "needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess",
                                         "canNotUseMemoryManagementFunctions", "canGetAndSetFMUstate",
                                         "canSerializeFMUstate", "providesDirectionalDerivative"])
            md.modelExchange.needsCompletedIntegratorStep = me.get("completedIntegratorStepNotNeeded") not in _TRUE
        for cs in root.findall("CoSimulation"):
            md.coSimulation = CoSimulation()
            _copy(cs, md.coSimulation, ["modelIdentifier", "needsExecutionTool", "canHandleVariableCommunicationStepSize",
                                        "canInterpolateInputs", "maxOutputDerivativeOrder", "canRunAsynchronuously",
                                        "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
                                        "canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative"])
        return
    for tag, cls, attr in (("ModelExchange", ModelExchange, "modelExchange"), ("CoSimulation", CoSimulation, "coSimulation"),
                           ("ScheduledExecution", ScheduledExecution, "scheduledExecution")):
        for element in root.findall(tag):
            obj = cls()
            _copy(element, obj)
            obj.canGetAndSetFMUstate = element.get("canGetAndSetFMUState") in _TRUE
            obj.canSerializeFMUstate = element.get("canSerializeFMUState") in _TRUE
            setattr(md, attr, obj)


def _fmi2_build(root: _Element) -> list:
    """FMI 2 build configurations (<SourceFiles> of the interfaces), as fmpy's classes: only
    ``lvca fmu`` and building a source FMU ask, so fmpy is imported then."""
    found = []
    for interface in root.findall("ModelExchange") + root.findall("CoSimulation"):
        identifier = interface.get("modelIdentifier")
        if found and found[0][0] == identifier:
            continue
        files = [f.get("name") for f in interface.findall("SourceFiles/File")]
        if files:
            found.append((identifier, files))
    if not found:
        return []
    return _LazyBuild(found)


class _LazyBuild(list):
    """fmpy BuildConfiguration objects made on first access (fmpy's classes need attrs)."""

    def __init__(self, found):
        super().__init__()
        self._found = found

    def _fill(self):
        if self._found is not None:
            from fmpy.model_description import BuildConfiguration, SourceFileSet

            for identifier, files in self._found:
                bc = BuildConfiguration(modelIdentifier=identifier)
                bc.sourceFileSets.append(SourceFileSet(sourceFiles=files))
                super().append(bc)
            self._found = None

    def __iter__(self):
        self._fill()
        return super().__iter__()

    def __len__(self):
        self._fill()
        return super().__len__()

    def __getitem__(self, i):
        self._fill()
        return super().__getitem__(i)

    def __bool__(self):
        return bool(self._found) or super().__len__() > 0

    def __reduce__(self):  # pickled (an isolated plant's worker) as the plain list
        self._fill()
        return (list, (list(super().__iter__()),))


def _type_definitions(root: _Element, md: Description, fmi2: bool) -> dict:
    types = {None: None}
    elements = root.findall("TypeDefinitions/SimpleType") if fmi2 else root.findall("TypeDefinitions/*")
    for t in elements:
        if fmi2:
            if not t.children:
                raise Unsupported(f"SimpleType {t.get('name')!r} without a type element")
            first = t.children[0]
            attrib = dict(first.attrib)
            attrib["relativeQuantity"] = attrib.get("relativeQuantity") in _TRUE
            if "name" in attrib or "type" in attrib:
                raise Unsupported("a SimpleType's type element with a name or type attribute")
            simple = SimpleType(name=t.get("name"), type=first.tag, **attrib)
            items = first.findall("Item")
        else:
            if t.tag not in _FMI3_TYPES:
                continue
            attrib = dict(t.attrib)
            attrib["relativeQuantity"] = attrib.get("relativeQuantity") in _TRUE
            if "type" in attrib:
                raise Unsupported("a type definition with a type attribute")
            simple = SimpleType(type=t.tag[:-4], **attrib)
            items = t.findall("Item")
        simple.items = [Item(**item.attrib) for item in items]
        md.typeDefinitions.append(simple)
        types[simple.name] = simple
    return types


def _variables(root: _Element, md: Description, fmi2: bool, types: dict) -> None:
    variables_element = root.find("ModelVariables")
    if variables_element is None:
        raise Unsupported("no ModelVariables")
    for element in variables_element:
        if element.get("name") is None:
            continue
        sv = ModelVariable(name=element.get("name"), valueReference=int(element.get("valueReference")))
        if fmi2:
            value = next((c for c in element.children
                          if c.tag in ("Real", "Integer", "Boolean", "String", "Enumeration")), None)
            if value is None:
                raise Unsupported(f"variable {sv.name!r} without a type element")
        else:
            value = element
            sv.intervalVariability = element.get("intervalVariability")
            sv.clocks = element.get("clocks")
        sv.type = value.tag
        sv.description = element.get("description")
        sv.causality = element.get("causality", "local")
        sv.variability = element.get("variability")
        sv.initial = element.get("initial")
        sv.sourceline = element.sourceline
        if element.tag in ("Binary", "String"):
            start = element.find("Start")
            if start is not None:
                sv.start = start.get("value")
        else:
            sv.start = value.get("start")
        sv.aliases = [VariableAlias(name=a.get("name"), description=a.get("description"),
                                    displayUnit=a.get("displayUnit")) for a in element.children if a.tag == "Alias"]
        if sv.type not in _TYPES:
            raise Unsupported(f"variable type {sv.type!r}")
        sv._python_type = _TYPES[sv.type]
        if sv.type in ("Real", "Float32", "Float64"):
            sv.unit = value.get("unit")
            sv.displayUnit = value.get("displayUnit")
            # fmpy asks `"relativeQuantity" in value`, which looks at child elements: never set
            sv.derivative = value.get("derivative")
            sv.nominal = value.get("nominal")
            sv.unbounded = value.get("unbounded") in _TRUE
        if sv.type in ("Real", "Enumeration") or sv.type.startswith(("Float", "Int")):
            sv.quantity = value.get("quantity")
            sv.min = value.get("min")
            sv.max = value.get("max")
        declared = value.get("declaredType")
        if declared not in types:
            raise Unsupported(f"undefined declaredType {declared!r}")
        sv.declaredType = types[declared]
        if sv.variability is None:
            if fmi2:
                sv.variability = "continuous"
            elif sv.causality in ("parameter", "calculatedParameter", "structuralParameter"):
                sv.variability = "fixed"
            elif sv.type in ("Float32", "Float64"):
                sv.variability = "continuous"
            else:
                sv.variability = "discrete"
        if sv.initial is None:
            try:
                sv.initial = _INITIAL[sv.variability][sv.causality]
            except KeyError:
                raise Unsupported("an illegal combination of causality and variability") from None
        for d in element.findall("Dimension"):
            start, vr = d.get("start"), d.get("valueReference")
            sv.dimensions.append(Dimension(start=int(start) if start is not None else None,
                                           valueReference=int(vr) if vr is not None else None))
        md.modelVariables.append(sv)
    by_vr = {v.valueReference: v for v in md.modelVariables}
    for v in md.modelVariables:
        shape = []
        for d in v.dimensions:
            if d.start is not None:
                shape.append(int(d.start))
            else:
                if d.valueReference not in by_vr:
                    raise Unsupported("a dimension of an unknown value reference")
                d.variable = by_vr[d.valueReference]
                shape.append(int(d.variable.start))
        v.shape = tuple(shape)
    md._by_vr = by_vr


def _structure(root: _Element, md: Description, fmi2: bool) -> None:
    variables = md.modelVariables
    if fmi2:
        for target, tag in ((md.outputs, "Outputs"), (md.derivatives, "Derivatives"),
                            (md.initialUnknowns, "InitialUnknowns")):
            for u in root.findall(f"ModelStructure/{tag}/Unknown"):
                unknown = Unknown(sourceline=u.sourceline, variable=_index(variables, u.get("index")))
                deps = u.get("dependencies")
                if deps is not None:
                    unknown.dependencies = ([_index(variables, i) for i in deps.strip().split(" ")]
                                            if len(deps) > 0 else [])
                kind = u.get("dependenciesKind")
                if kind is not None:
                    unknown.dependenciesKind = kind.strip().split(" ") if len(kind) > 0 else []
                target.append(unknown)
        for v in variables:
            if v.derivative is not None:
                index = int(v.derivative)
                if index == 0 or index > len(variables):
                    raise Unsupported("a derivative of an unknown index")
                v.derivative = variables[index - 1]
        del md._by_vr
        return
    by_vr = md._by_vr
    del md._by_vr
    aliases = []
    for v in variables:
        for alias in v.aliases:
            a = copy.copy(v)  # as attrs.evolve: the lists are shared
            a.name, a.alias = alias.name, v
            if alias.description:
                a.description = alias.description
            if alias.displayUnit:
                a.displayUnit = alias.displayUnit
            aliases.append(a)
    md.modelVariables += aliases

    def vr(text):
        try:
            return by_vr[int(text)]
        except (KeyError, ValueError):
            raise Unsupported(f"an unknown value reference {text!r}") from None

    for target, tag in ((md.outputs, "Output"), (md.derivatives, "ContinuousStateDerivative"),
                        (md.clockedStates, "ClockedState"), (md.initialUnknowns, "InitialUnknown"),
                        (md.eventIndicators, "EventIndicator")):
        for u in root.findall(f"ModelStructure/{tag}"):
            unknown = Unknown(sourceline=u.sourceline, variable=vr(u.get("valueReference")))
            if "dependencies" in u.attrib:
                deps = u.get("dependencies").strip()
                unknown.dependencies = [vr(d) for d in deps.split(" ")] if deps else []
            if "dependenciesKind" in u.attrib:
                kind = u.get("dependenciesKind").strip()
                unknown.dependenciesKind = kind.split(" ") if kind else []
            target.append(unknown)
    for v in md.modelVariables:
        if v.derivative is not None:
            v.derivative = vr(v.derivative)
        if v.clocks is not None:
            v.clocks = [vr(c) for c in v.clocks.strip().split(" ")]
    md.numberOfContinuousStates += sum(int(math.prod(u.variable.shape)) for u in md.derivatives)
    md.numberOfEventIndicators += sum(int(math.prod(u.variable.shape)) for u in md.eventIndicators)


def _index(variables: list, text) -> ModelVariable:
    """The variable at the 1-based ``index`` of an FMI 2 <Unknown> (fmpy: ``variables[i - 1]``)."""
    try:
        i = int(text)
        return variables[i - 1]
    except (TypeError, ValueError, IndexError):
        raise Unsupported(f"an unknown index {text!r}") from None
