"""``sweep`` on the user's own system: ``--system`` (an SSP or TOML of other FMUs) and ``--fmu``
(our hopper with their controller). A step-size study then takes the system itself at a finer
step as its reference (tests/unit/test_system_steps.py checks its orders against the exact
solution)."""

from __future__ import annotations

import csv
import shutil

import pytest

from cosim.cli import main
from cosim.system.spec import load_system
from cosim.system.ssp import export_ssp


@pytest.fixture(scope="module")
def oscillator_ssp(tmp_path_factory, oscillator_fmus):
    folder = tmp_path_factory.mktemp("oscillator")
    fmus = oscillator_fmus
    text = (f'[experiment]\nstop = 2.0\nstep = 0.01\ncoupling = "jacobi"\n\n[[components]]\nname = "a"\nfmu = "{fmus["Mass"]}"\n\n'
            f'[[components]]\nname = "b"\nfmu = "{fmus["Coupler"]}"\n')
    for source, target in [("a.x1", "b.x1"), ("a.v1", "b.v1"), ("b.F", "a.F")]:
        text += f'\n[[connections]]\nfrom = "{source}"\nto = "{target}"\n'
    (folder / "oscillator.toml").write_text(text)
    return export_ssp(load_system(folder / "oscillator.toml"), folder / "oscillator.ssp")


@pytest.fixture
def build_env(built_fmus, monkeypatch):
    build = next(iter(built_fmus.values())).parent
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(build))
    return build


def _orders(folder):
    with open(folder / "orders.csv") as stream:
        return {row["output"]: (float(row["order_max"]), float(row["order_rms"])) for row in csv.DictReader(stream)}


def test_a_step_size_study_of_another_tools_ssp_finds_the_couplings_order(oscillator_ssp, tmp_path, capsys, build_env):
    out = tmp_path / "steps"
    code = main(["sweep", "--system", str(oscillator_ssp), "--step-sizes", "2.5e-3", "1.25e-3", "6.25e-4", "--processes", "1",
                 "--out-dir", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "judged outputs (the default: every Real output; --outputs INST.VAR ... to choose): a.x1, a.v1, b.x2, b.v2, b.F" in printed.out
    assert "a reference run at h = 3.90625e-05 s (the finest / 16)" in printed.out and "(jacobi)" in printed.out
    orders = _orders(out)
    assert list(orders) == ["a.x1", "a.v1", "b.x2", "b.v2", "b.F"]
    assert all(0.95 < o < 1.15 for pair in orders.values() for o in pair), orders  # Jacobi: first order
    with open(out / "sensitivity.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [float(r["step_size"]) for r in rows] == [6.25e-4, 1.25e-3, 2.5e-3]
    assert float(rows[0]["a.x1:max_error"]) < float(rows[1]["a.x1:max_error"]) < float(rows[2]["a.x1:max_error"])
    # The system's own coupling unless asked: Gauss-Seidel too is first order here.
    code = main(["sweep", "--system", str(oscillator_ssp), "--coupling", "gauss-seidel", "--outputs", "a.x1", "--step-sizes", "2.5e-3",
                 "1.25e-3", "6.25e-4", "--processes", "1", "--out-dir", str(tmp_path / "gs")])
    assert code == 0 and "(gauss-seidel)" in capsys.readouterr().out
    assert list(_orders(tmp_path / "gs")) == ["a.x1"]


def test_the_hopper_with_the_users_controller_is_studied_against_itself_at_a_finer_step(build_env, tmp_path, capsys):
    mine = tmp_path / "MyController.fmu"
    shutil.copy(build_env / "ForceController.fmu", mine)
    out = tmp_path / "s"
    code = main(["sweep", "soft", "--fmu", f"controller={mine}", "--step-sizes", "4e-3", "2e-3", "1e-3", "--processes", "1",
                 "--out-dir", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "judged outputs (the default: the hopper's CoM and toe force" in printed.out
    assert f"of the soft hopper with controller={mine} (gauss-seidel)" in printed.out
    # The thesis law held over each step: first order, as its own study against the monolithic reference finds.
    body = _orders(out)["plant.body_height"]
    assert 0.8 < body[0] < 1.4 and 0.8 < body[1] < 1.4, body


def test_a_grid_with_a_swapped_controller_names_the_file_in_its_table(build_env, tmp_path, capsys):
    mine = tmp_path / "MyController.fmu"
    shutil.copy(build_env / "ForceController.fmu", mine)
    code = main(["sweep", "undisturbed", "--fmu", f"controller={mine}", "--grid", "plant.body_mass=10,10.5", "--processes", "1",
                 "--out-dir", str(tmp_path / "g")])
    assert code == 0, capsys.readouterr().err
    with open(tmp_path / "g" / "sweep.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [r["controller"] for r in rows] == ["controller=MyController.fmu"] * 2
    # The same FMU as ours gives our numbers: the swap reached the runs.
    code = main(["sweep", "undisturbed", "--grid", "plant.body_mass=10,10.5", "--processes", "1", "--out-dir", str(tmp_path / "ours")])
    assert code == 0
    with open(tmp_path / "ours" / "sweep.csv") as stream:
        ours = list(csv.DictReader(stream))
    assert [r["max_body_error_mm"] for r in rows] == [r["max_body_error_mm"] for r in ours]


@pytest.mark.parametrize(("arguments", "said"), [
    (["--step-sizes", "2e-3", "1e-3", "--outputs", "a.x", "b.F"], "--outputs a.x: the system has no Real output of that name (did you mean 'a.x1'?)"),
    (["--step-sizes", "1e-3"], "--step-sizes: a step-size study needs at least two steps, got 1"),
    (["--grid", "b.kcc=100,200"], "--grid b.kcc=100,200: b has no variable 'kcc' (did you mean 'kc'?)"),
])
def test_bad_input_for_a_system_study_is_named_before_any_run(oscillator_ssp, tmp_path, capsys, arguments, said, build_env):
    code = main(["sweep", "--system", str(oscillator_ssp), *arguments, "--processes", "1", "--out-dir", str(tmp_path / "x")])
    assert code == 2
    assert said in capsys.readouterr().err


def test_a_sweep_needs_a_scenario_or_a_system(tmp_path, capsys, build_env):
    assert main(["sweep", "--step-sizes", "2e-3", "1e-3", "--out-dir", str(tmp_path / "x")]) == 2
    assert "give a scenario (undisturbed, drop, soft or random), or --system FILE" in capsys.readouterr().err


def test_a_grid_of_another_tools_ssp_gives_each_outputs_statistics(oscillator_ssp, tmp_path, capsys, build_env):
    out = tmp_path / "grid"
    code = main(["sweep", "--system", str(oscillator_ssp), "--grid", "b.kc=50,100,200", "--outputs", "a.x1", "--processes", "1",
                 "--out-dir", str(out)])
    assert code == 0, capsys.readouterr().err
    with open(out / "sweep.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [r["b.kc"] for r in rows] == ["50", "100", "200"]
    assert list(rows[0]) == ["step_size", "b.kc", "a.x1:min", "a.x1:max", "a.x1:final", "a.x1:max_deviation", "wall_time_s", "error"]
    # kc = 100 is the system's own value: the nominal run, so no deviation; the others deviate.
    assert float(rows[1]["a.x1:max_deviation"]) == 0.0
    assert float(rows[0]["a.x1:max_deviation"]) > 0.01 and float(rows[2]["a.x1:max_deviation"]) > 0.01
    # The start of every run is the mass's own x0 = 0.1 m.
    assert all(float(r["a.x1:max"]) >= 0.1 for r in rows)


def test_robustness_of_another_tools_ssp_reports_each_outputs_range_and_failures(oscillator_ssp, tmp_path, capsys, build_env):
    out = tmp_path / "box"
    code = main(["robustness", "--system", str(oscillator_ssp), "--vary", "b.kc=50:200", "--vary", "a.m1=0.9:1.1", "--samples", "3",
                 "--outputs", "a.x1", "b.F", "--processes", "1", "--out-dir", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    with open(out / "robustness.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [r["case"] for r in rows] == ["corner"] * 4 + ["sample"] * 3 and not any(r["error"] for r in rows)
    summary = (out / "summary.md").read_text()
    assert "7 runs over b.kc 50 to 200, a.m1 0.9 to 1.1; 0 failed." in summary
    largest = max(float(r["a.x1:max_deviation"]) for r in rows)
    assert f"| a.x1 | {min(float(r['a.x1:min']) for r in rows):.6g} | " in summary and f"| {largest:.6g} |" in summary


@pytest.mark.parametrize(("arguments", "said"), [
    (["--vary", "b.kcc=50:200"], "--vary b.kcc=50:200: b has no variable 'kcc' (did you mean 'kc'?)"),
    (["--vary", "b.kc=50:200", "--controller", "force"], "--controller: a --system names its own controller"),
    (["--vary", "b.kc=50:200", "--outputs", "a.y"], "--outputs a.y: the system has no Real output of that name"),
])
def test_robustness_of_a_system_refuses_bad_input_before_any_run(oscillator_ssp, tmp_path, capsys, build_env, arguments, said):
    assert main(["robustness", "--system", str(oscillator_ssp), *arguments, "--out-dir", str(tmp_path / "x")]) == 2
    assert said in capsys.readouterr().err
    assert not (tmp_path / "x" / "robustness.csv").exists()


def test_a_grid_of_a_system_keeps_a_journal_and_resumes_only_its_own_sweep(oscillator_ssp, tmp_path, capsys, build_env, monkeypatch):
    from cosim.studies.journal import Journal

    command = ["sweep", "--system", str(oscillator_ssp), "--grid", "b.kc=50,100", "--processes", "1", "--out-dir", str(tmp_path / "g")]
    with monkeypatch.context() as patch:  # interrupted just before the table: the journal stays
        patch.setattr(Journal, "remove", lambda self: None)
        assert main([*command, "--outputs", "a.x1"]) == 0
    capsys.readouterr()
    assert main([*command, "--outputs", "b.F", "--resume"]) == 2
    assert 'outputs: journal ["a.x1"], now ["b.F"]' in capsys.readouterr().err
    assert main([*command, "--outputs", "a.x1", "--resume"]) == 0
    assert "resuming: 3 finished runs" in capsys.readouterr().out  # the nominal run and both points
    assert not (tmp_path / "g" / "journal").exists()


# Written by hand as another tool writes an SSP: only the connected connectors, the FMUs under
# names and folders of its own, a parameter in an inline parameter set, no annotation of ours
# (no step, no coupling: the study's steps and Gauss-Seidel).
_THIRD_PARTY_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="TwoMasses" generationTool="a hand, as another tool">
  <ssd:System name="Root">
    <ssd:Elements>
      <ssd:Component name="left" source="resources/models/first_mass.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x1" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v1" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="left">
                <ssv:Parameters><ssv:Parameter name="x0"><ssv:Real value="0.2"/></ssv:Parameter></ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="right" source="resources/models/coupling_mass.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="x1" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v1" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x2" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="left" startConnector="x1" endElement="right" endConnector="x1"/>
      <ssd:Connection startElement="left" startConnector="v1" endElement="right" endConnector="v1"/>
      <ssd:Connection startElement="right" startConnector="F" endElement="left" endConnector="F"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""


def test_a_step_size_study_of_a_hand_written_ssp_takes_the_system_at_a_finer_step(oscillator_fmus, tmp_path, capsys, build_env):
    import zipfile

    ssp = tmp_path / "two-masses.ssp"
    def pack(path, ssd):
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("SystemStructure.ssd", ssd)
            archive.write(oscillator_fmus["Mass"], "resources/models/first_mass.fmu")
            archive.write(oscillator_fmus["Coupler"], "resources/models/coupling_mass.fmu")
        return path

    pack(ssp, _THIRD_PARTY_SSD)
    out = tmp_path / "steps"
    code = main(["sweep", "--system", str(ssp), "--step-sizes", "5e-3", "2.5e-3", "1.25e-3", "--processes", "1", "--out-dir", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    # Every Real output of the FMUs, connected or not (the Coupler's v2 has no connector).
    assert "(the default: every Real output; --outputs INST.VAR ... to choose): left.x1, left.v1, right.x2, right.v2, right.F" in printed.out
    assert "a reference run at h = 7.8125e-05 s (the finest / 16)" in printed.out and "(gauss-seidel)" in printed.out
    orders = _orders(out)
    assert all(0.9 < o < 1.2 for pair in orders.values() for o in pair), orders  # Gauss-Seidel: first order
    with open(out / "sensitivity.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert float(rows[0]["left.x1:max_error"]) < float(rows[-1]["left.x1:max_error"])
    # The inline parameter reached the run: x1 starts at 0.2, not the FMU's 0.1.
    assert main(["run", "--system", str(ssp), "--step-size", "1e-3", "--output", str(tmp_path / "run.csv")]) == 0
    with open(tmp_path / "run.csv") as stream:
        assert float(next(csv.DictReader(stream))["left.x1"]) == 0.2
    # The same set outside ssd:ParameterValues is not SSP: said, not read past.
    stray = pack(tmp_path / "stray.ssp", _THIRD_PARTY_SSD.replace("<ssd:ParameterValues>", "").replace("</ssd:ParameterValues>", ""))
    assert main(["run", "--system", str(stray), "--output", str(tmp_path / "stray.csv")]) == 2
    assert "component 'left': a ParameterBinding holds <ParameterSet>; SSP 1.0 puts an inline parameter set inside" in capsys.readouterr().err


def test_random_terrains_take_a_swapped_controller_and_a_system(build_env, tmp_path, capsys):
    mine = tmp_path / "MyController.fmu"
    shutil.copy(build_env / "ForceController.fmu", mine)

    def table(folder):
        with open(tmp_path / folder / "sweep.csv") as stream:
            return list(csv.DictReader(stream))

    common = ["--terrain-seeds", "3..4", "--processes", "1"]
    assert main(["sweep", "random", *common, "--out-dir", str(tmp_path / "ours")]) == 0
    assert main(["sweep", "random", "--fmu", f"controller={mine}", *common, "--out-dir", str(tmp_path / "mine")]) == 0
    ours, swapped = table("ours"), table("mine")
    assert [r["controller"] for r in swapped] == ["controller=MyController.fmu"] * 2
    assert [(r["terrain_seed"], r["max_body_error_mm"]) for r in swapped] == [(r["terrain_seed"], r["max_body_error_mm"]) for r in ours]
    # A system of one's own on the same terrains: each seed its own run, judged by its outputs.
    assert main(["export-ssp", "--scenario", "random", "--fmu", f"controller={mine}", "--output", str(tmp_path / "mine.ssp")]) == 0
    assert main(["sweep", "--system", str(tmp_path / "mine.ssp"), *common, "--out-dir", str(tmp_path / "ssp")]) == 0
    capsys.readouterr()
    rows = table("ssp")
    assert [r["ground.terrain_seed"] for r in rows] == ["3", "4"] and all(not r["error"] for r in rows)
    assert rows[0]["plant.body_height:min"] != rows[1]["plant.body_height:min"]  # two terrains, two runs


def test_the_exports_take_a_system_as_run_does(oscillator_ssp, tmp_path, capsys, build_env):
    import zipfile

    for command in ("export-ssp", "export-fmu"):
        target = tmp_path / f"{command}.{'ssp' if command == 'export-ssp' else 'fmu'}"
        assert main([command, "--system", str(oscillator_ssp), "--output", str(target)]) == 0, capsys.readouterr().err
        with zipfile.ZipFile(target) as archive:
            assert any(name.endswith("Coupler.fmu") or name.endswith(".so") for name in archive.namelist())
    assert main(["export-ssp", str(oscillator_ssp), "--system", str(tmp_path / "other.ssp"), "--output", str(tmp_path / "x.ssp")]) == 2
    assert "give one system file" in capsys.readouterr().err and not (tmp_path / "x.ssp").exists()
