"""Reading SSPs written by hand, as another tool would write them, one feature at a time.

No FMU is opened here: what the reader makes of an archive is a :class:`SystemSpec`, compared
field by field with what the SSD says. Every broken archive must be refused with every problem
at once, each naming the component, connection or attribute and the value found.
"""

import zipfile

import pytest

from cosim.errors import SystemDescriptionError
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment
from cosim.system.ssp import load_ssp

HEAD = ('<?xml version="1.0"?>'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="made">')
OURS = "org.hopper-cosim.experiment"


def archive(tmp_path, system: str, experiment: str = "", files: dict | None = None):
    """An SSP whose SSD holds ``system`` (the ssd:System's inside) and ``experiment``."""
    path = tmp_path / "made.ssp"
    with zipfile.ZipFile(path, "w") as stream:
        stream.writestr("SystemStructure.ssd", f'{HEAD}<ssd:System name="s">{system}</ssd:System>{experiment}'
                                               "</ssd:SystemStructureDescription>")
        for name, text in (files or {}).items():
            stream.writestr(name, text)
    return path


def component(name: str, inside: str = "", attributes: str = "") -> str:
    return f'<ssd:Component name="{name}" source="resources/{name}.fmu"{attributes}>{inside}</ssd:Component>'


def parameters(*entries: tuple[str, str, str]) -> str:
    """An inline ssv:ParameterSet of (name, kind, value) entries."""
    inside = "".join(f'<ssv:Parameter name="{n}"><ssv:{k} value="{v}"/></ssv:Parameter>' for n, k, v in entries)
    return f'<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{inside}</ssv:Parameters></ssv:ParameterSet>'


def elements(*components: str) -> str:
    return f"<ssd:Elements>{''.join(components)}</ssd:Elements>"


def problems_of(path) -> list[str]:
    with pytest.raises(SystemDescriptionError) as caught:
        load_ssp(path)
    return caught.value.problems


def test_inline_parameters_of_every_type_with_a_prefix_taken_off(tmp_path):
    inline = parameters(("plant.mass", "Real", "12.5"), ("plant.count", "Integer", "3"), ("plant.locked", "Boolean", "1"),
                        ("plant.free", "Boolean", "false"), ("plant.label", "String", "soft"),
                        ("plant.mode", "Enumeration", "2"), ("other", "Real", "1"))
    binding = f'<ssd:ParameterBindings><ssd:ParameterBinding prefix="plant."><ssd:ParameterValues>{inline}' \
              "</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    system = load_ssp(archive(tmp_path, elements(component("plant", binding))))
    start = system.components[0].start
    assert start == {"mass": 12.5, "count": 3, "locked": True, "free": False, "label": "soft", "mode": 2, "other": 1.0}
    assert [type(start[k]) for k in ("mass", "count", "locked", "label")] == [float, int, bool, str]


def test_parameters_from_an_ssv_file(tmp_path):
    ssv = ('<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
           'version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="gain"><ssv:Real value="2"/></ssv:Parameter>'
           "</ssv:Parameters></ssv:ParameterSet>")
    binding = '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv"/></ssd:ParameterBindings>'
    system = load_ssp(archive(tmp_path, elements(component("ctl", binding)), files={"resources/p.ssv": ssv}))
    assert system.components[0].start == {"gain": 2.0}


def test_connections_and_their_linear_transformations_with_defaults(tmp_path):
    def connection(ends: str, inside: str = "") -> str:
        a, b, c, d = ends.split()
        return (f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}">'
                f"{inside}</ssd:Connection>")
    links = "<ssd:Connections>" + "".join([
        connection("a x b u"),
        connection("b y a f", '<ssc:LinearTransformation offset="0.5"/>'),
        connection("b z a g", '<ssc:LinearTransformation factor="1e-3"/>'),
        connection("a w b v", '<ssc:LinearTransformation factor="2" offset="-1"/>'),
    ]) + "</ssd:Connections>"
    system = load_ssp(archive(tmp_path, elements(component("a"), component("b")) + links))
    assert system.connections == (ConnectionSpec("a.x", "b.u", 1.0, 0.0), ConnectionSpec("b.y", "a.f", 1.0, 0.5),
                                  ConnectionSpec("b.z", "a.g", 1e-3, 0.0), ConnectionSpec("a.w", "b.v", 2.0, -1.0))
    assert [c.fmu for c in system.components] == ["resources/a.fmu", "resources/b.fmu"]


def test_the_experiment_with_our_annotation_in_full(tmp_path):
    experiment = (
        '<ssd:DefaultExperiment startTime="0.25" stopTime="1.5"><ssd:Annotations>'
        f'<ssc:Annotation type="{OURS}"><Experiment step="0.002" coupling="jacobi" order="b a" tolerance="1e-6">'
        '<Component name="a" isolate="true" tolerance="1e-9"/><Component name="b" isolate="false" step_multiple="3"/></Experiment>'
        "</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>")
    system = load_ssp(archive(tmp_path, elements(component("a"), component("b")), experiment))
    assert system.experiment == Experiment(0.25, 1.5, 0.002, "jacobi", ("b", "a"), 1e-6)
    assert system.components == (ComponentSpec("a", "resources/a.fmu", {}, 1, 1e-9, True),
                                 ComponentSpec("b", "resources/b.fmu", {}, 3, None, False))


def test_our_annotation_without_attributes_and_another_tools_annotation(tmp_path):
    bare = f'<ssc:Annotation type="{OURS}"><Experiment/></ssc:Annotation>'
    theirs = '<ssc:Annotation type="com.example.tool"><Experiment step="0.5" coupling="jacobi" tolerance="1"/></ssc:Annotation>'
    for annotations, step in ((bare, 1e-3), (theirs, 1e-3), (theirs + bare, 1e-3)):
        experiment = f'<ssd:DefaultExperiment stopTime="1"><ssd:Annotations>{annotations}</ssd:Annotations></ssd:DefaultExperiment>'
        system = load_ssp(archive(tmp_path, elements(component("a")), experiment))
        assert system.experiment == Experiment(0.0, 1.0, step, "gauss-seidel", None, None)


def test_an_ssp_without_an_experiment_takes_the_defaults(tmp_path):
    system = load_ssp(archive(tmp_path, elements(component("a"))))
    assert system.experiment == Experiment()
    assert system.components == (ComponentSpec("a", "resources/a.fmu"),)


def test_every_problem_of_an_archive_is_reported_at_once(tmp_path):
    where = f"{tmp_path / 'made.ssp'}: SystemStructure.ssd"
    bad = parameters(("r", "Real", "fast"), ("i", "Integer", "1.5"), ("b", "Boolean", "yes"))
    no_value = '<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="n"/></ssv:Parameters></ssv:ParameterSet>'
    bindings = (f"<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>{bad}</ssd:ParameterValues>"
                f"</ssd:ParameterBinding><ssd:ParameterBinding><ssd:ParameterValues>{no_value}</ssd:ParameterValues>"
                '</ssd:ParameterBinding><ssd:ParameterBinding source="resources/broken.ssv"/></ssd:ParameterBindings>')
    # The unsupported component first: the components after it are still read and checked.
    system = elements(component("sub", attributes=' type="application/x-ssp-definition"'), component("a", bindings)) + (
        '<ssd:Connections><ssd:Connection startElement="a" startConnector="x" endElement="a" endConnector="u">'
        '<ssc:LinearTransformation factor="twice"/></ssd:Connection>'
        '<ssd:Connection startElement="a" startConnector="y" endElement="a" endConnector="v">'
        '<ssc:MapTransformation/></ssd:Connection></ssd:Connections>')
    experiment = ('<ssd:DefaultExperiment startTime="soon" stopTime="later"><ssd:Annotations>'
                  f'<ssc:Annotation type="{OURS}"><Experiment step="small" tolerance="tiny">'
                  '<Component name="a" isolate="yes" tolerance="fine" step_multiple="0"/></Experiment></ssc:Annotation>'
                  "</ssd:Annotations></ssd:DefaultExperiment>")
    problems = problems_of(archive(tmp_path, system, experiment, {"resources/broken.ssv": "<ssv:ParameterSet"}))
    assert problems[0] == f"{where}: component 'sub' is of type 'application/x-ssp-definition'; only FMUs are supported"
    problems = problems[1:]
    assert problems[:5] == [
        f"{where}: component 'a', parameter 'r': Real value 'fast' is not valid",
        f"{where}: component 'a', parameter 'i': Integer value '1.5' is not valid",
        f"{where}: component 'a', parameter 'b': Boolean value 'yes' is not valid",
        f"{where}: component 'a', parameter 'n': no ssv:Real, ssv:Integer, ssv:Boolean or ssv:String value",
    ] + [problems[4]]
    assert problems[4].startswith(f"{where}: resources/broken.ssv: not well-formed XML: ")
    assert problems[5:] == [
        f"{where}: connection a.x -> a.u: invalid linear transformation",
        f"{where}: connection a.y -> a.v: only linear transformations are supported",
        f"{where}: DefaultExperiment startTime = 'soon' is not a number",
        f"{where}: DefaultExperiment stopTime = 'later' is not a number",
        f"{where}: annotation step 'small' is not a number",
        f"{where}: annotation isolate 'yes' must be true or false",
        f"{where}: annotation step_multiple '0' must be an integer >= 1",
        f"{where}: annotation tolerance 'tiny' is not a number",
        f"{where}: annotation tolerance 'fine' is not a number",
    ]


def test_a_component_without_a_name_is_refused_by_the_system_checks(tmp_path):
    path = archive(tmp_path, elements('<ssd:Component source="resources/a.fmu"/>'))
    assert problems_of(path) == [f"{path}: components[0]: name = '' must be an identifier (letters, digits, _)"]


@pytest.mark.parametrize("root, message", [
    ('<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0"/>',
     "no ssd:System"),
    ('<SystemStructureDescription version="1.0"/>', "the root is 'SystemStructureDescription', not ssd:SystemStructureDescription"),
])
def test_an_ssd_of_the_wrong_shape_is_named(tmp_path, root, message):
    path = tmp_path / "made.ssp"
    with zipfile.ZipFile(path, "w") as stream:
        stream.writestr("SystemStructure.ssd", root)
    assert problems_of(path) == [f"{path}: SystemStructure.ssd: {message}"]


def test_the_extracted_archive_lives_as_long_as_its_system(tmp_path):
    system = load_ssp(archive(tmp_path, elements(component("a")), files={"resources/a.fmu": "not an fmu"}))
    folder = system.base_dir
    assert (folder / "resources" / "a.fmu").read_text() == "not an fmu"
    assert folder.name.startswith("hopper-cosim-ssp-owner-")
    del system
    import gc

    gc.collect()
    assert not folder.exists()
