"""Every problem the scenario loader reports names where it is ([table].key, [[events]] #n:
key, the file) and what is wrong with the value given (the value, the bound, the unit); and
a value at a bound is accepted on the side the message says. One explicit case per problem,
so a message that loses its key or its value, or a bound moved by one, fails here.

The assertions check the important parts of a message (its location prefix and the value,
bound and unit in it), not its whole wording."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.scenario.reader import ScenarioError, load_scenario

RIG = '[time]\nstop = 2.0\nstep = 0.01\n[plant]\nconfig = "rig"\n'


def write(tmp_path: Path, body: str, top: str = "", base: str = RIG) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(top + base + body)
    return path


def problems_of(tmp_path: Path, fmu_dir: Path, body: str, top: str = "", base: str = RIG):
    path = write(tmp_path, body, top, base)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, fmu_dir)
    assert err.value.path == path
    # the exception's text names the file on every line
    assert str(err.value).splitlines() == [f"{path}: {p}" for p in err.value.problems]
    return err.value.problems


def expect(found: list[str], *wanted: tuple[str, ...]) -> None:
    """Exactly one problem per `wanted` entry, in order; each starts with its location
    (entry[0], often with the rule's first words) and contains the other parts; a part
    ending in "$" is how the message ends (its last hint)."""
    assert len(found) == len(wanted), found
    for problem, (where, *parts) in zip(found, wanted, strict=True):
        if where.endswith("$"):  # a short rule with no value in it: the whole message
            assert problem == where[:-1], (problem, where)
        assert problem.startswith(where.removesuffix("$")), (problem, where)
        for part in parts:
            if part.endswith("$"):
                assert problem.endswith(part[:-1]), (problem, part)
            else:
                assert part in problem, (problem, part)


# (id, text before [time], text after the [plant] table, expected problems)
CASES = [
    # ---- [time] ----
    ("stop too long", "", "[time]\nstop = 1000001.0\nstep = 0.01\n",
     [("[time].stop: ", "1000001.0 s", "longer than", "1e+06 s")]),
    ("too many steps", "", "[time]\nstop = 1000000.0\nstep = 0.01\n",
     [("[time]: ", "1e+08 steps", "more than the 2e+07", "use a longer step or a shorter run$")]),
    ("step too short", "", "[time]\nstop = 1.0\nstep = 0.0000009\n",
     [("[time].step: ", "9e-07 s", "shorter than the 1e-06 s")]),
    ("stop not whole", "", "[time]\nstop = 1.0000001\n",
     [("[time].stop: ", "1.0000001 s", "whole number of 0.01 s steps")]),
    ("unknown time key", "", "[time]\nstop = 1.0\nstp = 1\n",
     [("[time].stp: ", "unknown key")]),
    ("stop zero", "", "[time]\nstop = 0\n", [("[time].stop: ", "> 0", "got 0")]),
    ("stop missing", "", "[time]\nstep = 0.01\n", [("[time].stop: ", "required")]),
    ("step zero", "", "[time]\nstop = 1.0\nstep = 0.0\n", [("[time].step: ", "> 0", "got 0")]),
    # a bad step is one problem: the positioner's sample time and the sensors' delays are not
    # compared with it (nor with a stand-in)
    ("step too short, positioner and delay", "", "[time]\nstop = 1.0\nstep = 0.0000009\n"
     '[controller]\nmode = "positioning"\n[sensors.theta1]\ndelay_s = 0.02\n',
     [("[time].step: ", "9e-07 s", "shorter than the 1e-06 s")]),
    # without a stop nothing is compared with it (the window, a delay, an event's time)
    ("stop missing, with times", "", "[time]\nstep = 0.01\n[plant]\nconfig = 'rig'\n"
     "[evaluation]\nwindow_s = 5.0\n[sensors.theta1]\ndelay_s = 5.0\n"
     "[[events]]\ntime = 7.0\ntarget = 'controller.K'\nvalue = 1.0\n",
     [("[time].stop: required$",)]),
    # ---- [evaluation] ----
    ("window longer than run", "", RIG + "[evaluation]\nwindow_s = 2.5\n",
     [("[evaluation].window_s: ", "2.5 s", "longer than the run (2.0 s)")]),
    ("band above 90", "", RIG + "[evaluation]\nband_deg = 90.5\n",
     [("[evaluation].band_deg: ", "90.5 deg", "(0, 90] deg")]),
    ("window zero", "", RIG + "[evaluation]\nwindow_s = 0\n",
     [("[evaluation].window_s: must be > 0, got 0.0$",)]),
    ("band zero", "", RIG + "[evaluation]\nband_deg = 0.0\n",
     [("[evaluation].band_deg: must be > 0, got 0.0$",)]),
    ("dwell negative", "", RIG + "[evaluation]\nstability_dwell_s = -0.5\n",
     [("[evaluation].stability_dwell_s: must be >= 0.0, got -0.5$",)]),
    ("unknown evaluation key", "", RIG + "[evaluation]\nband = 1\n",
     [("[evaluation].band: ", "unknown key")]),
    ("unknown master key", "", RIG + "[master]\nalgo = 1\n",
     [("[master].algo: ", "unknown key")]),
    ("unknown algorithm", "", RIG + '[master]\nalgorithm = "gauss"\n',
     [("[master].algorithm: ", "'jacobi'", "got 'gauss'")]),
    # ---- [plant] ----
    ("initial beyond 90", "", RIG + "[plant.initial]\ntheta1_deg = 90.5\n",
     [("[plant.initial].theta1_deg: ", "90.5 deg", "[-90, 90] deg")]),
    ("initial beyond -90", "", RIG + "[plant.initial]\npsi2_deg = -91\n",
     [("[plant.initial].psi2_deg: ", "-91 deg", "[-90, 90] deg")]),
    ("initial not a number", "", RIG + "[plant.initial]\ntheta2_deg = 'x'\n",
     [("[plant.initial].theta2_deg: ", "must be a number", "got 'x'")]),
    ("initial unknown angle", "", RIG + "[plant.initial]\nphi_deg = 1\n",
     [("[plant.initial].phi_deg: ", "unknown key")]),
    ("taglines not a bool", "", '[time]\nstop = 2.0\n[plant]\nconfig = "rig"\ntaglines = 1\n',
     [("[plant].taglines: ", "true or false", "got 1")]),
    ("unknown plant key", "", '[time]\nstop = 2.0\n[plant]\nconfig = "rig"\ncfg = 1\n',
     [("[plant].cfg: ", "unknown key")]),
    ("unknown config", "", '[time]\nstop = 2.0\n[plant]\nconfig = "lab"\n',
     [("[plant].config: ", "'full_scale'", "'rig'", "got 'lab'")]),
    ("unknown payload", "", RIG + 'payload = "box"\n',
     [("[plant].payload: ", "'sbp'", "'none'", "got 'box'")]),
    ("unknown suspension", "", RIG + 'suspension = "claw"\n',
     [("[plant].suspension: ", "'hook'", "'aspd'", "got 'claw'")]),
    ("unknown plant parameter", "", RIG + "[plant.params]\nnope = 1.0\n",
     [("[plant.params].nope: unknown parameter$",)]),
    # the controller's hoist length band against the plant's hoist (rig: 1.2 m)
    ("hoist outside the controller band", "", RIG + "[controller.params]\n"
     "hoist_length_min = 2.0\n",
     [("[plant.params].hoist.length: 1.2 m is outside MtapsController's hoist length band "
       "[2, 500] m (hoist_length_min/max)", "hold the pretensions on every step$")]),
    # ---- [controller] ----
    ("controller param infinite", "", RIG + "[controller.params]\nK = inf\n",
     [("[controller.params].K: ", "finite number", "got inf")]),
    # a parameter already refused is not checked again in the FMU's relations
    ("controller param infinite in a relation", "", RIG + "[controller.params]\ndelta_1 = inf\n",
     [("[controller.params].delta_1: must be a finite number, got inf$",)]),
    ("unknown mode", "", RIG + '[controller]\nmode = "pid"\n',
     [("[controller].mode: ", "'tension_law'", "got 'pid'")]),
    ("mode in params", "", RIG + "[controller.params]\nmode = 1\n",
     [("[controller.params].mode: ", "[controller].mode")]),
    ("unknown controller param", "", RIG + "[controller.params]\nKx = 1.0\n",
     [("[controller.params].Kx: ", "MtapsController has no such parameter", "'K'")]),
    ("controller param out of range", "", RIG + "[controller.params]\nK = -1.0\n",
     [("[controller.params].K: ", "-1 is outside [0, 1e+09]", "(MtapsController's range)")]),
    ("unknown controller key", "", RIG + "[controller]\nmod = 1\n",
     [("[controller].mod: ", "unknown key")]),
    ("params_file empty", "", RIG + '[controller]\nparams_file = ""\n',
     [("[controller].params_file: must name a file$",)]),
    ("params_file not a string", "", RIG + "[controller]\nparams_file = 3\n",
     [("[controller].params_file: ", "must be a string, got 3")]),
    ("positioning on MtapsController", "",
     RIG + '[controller]\nmode = "positioning"\nfmu = "{fmus}/MtapsController.fmu"\n',
     [("[controller].mode: ", "'positioning'", "'nx' parameter", "(MtapsPositioner.fmu)",
       "MtapsController.fmu (MtapsController) has none")]),
    ("tension law on MtapsPositioner", "",
     RIG + '[controller]\nmode = "tension_law"\nfmu = "{fmus}/MtapsPositioner.fmu"\n',
     [("[controller].mode: ", "'tension_law'", "'mode' parameter", "(MtapsController.fmu)",
       "MtapsPositioner.fmu (MtapsPositioner) has none")]),
    ("positioner sample time", "",
     RIG + '[controller]\nmode = "positioning"\n[controller.params]\nsample_time = 0.02\n',
     [("[time].step: ", "0.01 s differs", "sample_time 0.02 s",
       "s (its design holds for one sample time; set [time].step or use a design for this "
       "step)$")]),
    ("positioner nx a fraction", "",
     RIG + '[controller]\nmode = "positioning"\n[controller.params]\nnx = 1.5\n',
     [("[controller.params].nx: nx is an Integer, got 1.5 (MtapsPositioner's range)$",)]),
    ("positioner nx beyond its slots", "",
     RIG + '[controller]\nmode = "positioning"\n[controller.params]\nnx = 33\n',
     [("[controller.params].nx: ", "33 is outside [0, 32]", "(MtapsPositioner's range)")]),
    # a bad fmu value is one problem: the built default stands in, not a file of that name
    ("controller fmu not a string", "", RIG + "[controller]\nfmu = 3\n",
     [("[controller].fmu: must be a string, got 3$",)]),
    ("controller fmu missing", "", RIG + '[controller]\nfmu = "missing.fmu"\n',
     [("[controller].fmu: FMU file {dir}/missing.fmu not found", "(check the path)$")]),
    ("ship fmu missing", "", RIG + '[ship]\nfmu = "missing.fmu"\n',
     [("[ship].fmu: FMU file {dir}/missing.fmu not found", "(check the path)$")]),
    # an FMU missing: no port is known, so sensors, events and connections wait for it
    ("ports unknown", "", RIG + '[ship]\nfmu = "nope.fmu"\n[sensors.thetaa1]\nbias = 1.0\n'
     '[[events]]\ntime = 1.0\ntarget = "crane.nope"\nkind = "input"\nvalue = 1.0\n'
     '[[connections]]\nsource = "ship.nope"\ntarget = "crane.roll"\n'
     '[[connections]]\nsource = ""\ntarget = "crane.tension_cmd_1"\n',
     [("[ship].fmu: FMU file {dir}/nope.fmu not found (check the path)$",)]),
    ("controller fmu not an fmu", "", RIG + '[controller]\nfmu = "s.toml"\n',
     [("[controller].fmu: controller: FMU {dir}/s.toml refused: not a valid FMU",)]),
    ("ship fmu not an fmu", "", RIG + '[ship]\nfmu = "s.toml"\n',
     [("[ship].fmu: ship: FMU {dir}/s.toml refused: not a valid FMU",)]),
    ("both fmus not fmus", "", RIG + '[ship]\nfmu = "s.toml"\n[controller]\nfmu = "s.toml"\n',
     [("[ship].fmu: ship: FMU {dir}/s.toml refused",),
      ("[controller].fmu: controller: FMU {dir}/s.toml refused",)]),
    # ---- [paper] ----
    ("paper not a table", 'paper = 3\n', None, [("paper: must be a table$",)]),
    ("paper table 6", "", RIG + "[paper]\ntable = 6\ncase = 'SS4'\n",
     [("[paper].table: ", "2, 3, 4 or 5", "got 6")]),
    ("paper case missing", "", RIG + "[paper]\ntable = 2\n",
     [("[paper].case: required (a case of paper-tables.csv)$",)]),
    ("paper column", "", RIG + "[paper]\ntable = 2\ncase = 'x'\ncolumn = 'bad'\n",
     [("[paper].column: ", "'without'", "'positioning'", "got 'bad'")]),
    ("paper unknown key", "", RIG + "[paper]\ntable = 5\ncase = 'x'\nextra = 1\n",
     [("[paper].extra: ", "unknown key")]),
    # ---- [sensors] ----
    ("sensor seed negative", "", RIG + "[sensors]\nseed = -1\n",
     [("[sensors].seed: ", "non-negative integer", "got -1")]),
    ("sensor seed bool", "", RIG + "[sensors]\nseed = true\n",
     [("[sensors].seed: ", "non-negative integer", "got True")]),
    ("sensor seed float", "", RIG + "[sensors]\nseed = 1.0\n",
     [("[sensors].seed: ", "non-negative integer", "got 1.0")]),
    ("sensor not a table", "", RIG + "[sensors]\ntheta1 = 3\n",
     [("[sensors].theta1: ", "must be a table")]),
    ("sensor unknown output", "", RIG + "[sensors.thetaa1]\nnoise_std = 1\n",
     [("[sensors].thetaa1: ", "no output 'thetaa1'", "'theta1'")]),
    ("every sensor is checked", "", RIG + "[sensors]\ntheta1 = 3\n[sensors.thetaa1]\nbias = 1\n"
     "[sensors.psi1]\nnoise_std = -1\n",
     [("[sensors].theta1: ", "must be a table"), ("[sensors].thetaa1: ", "no output 'thetaa1'"),
      ("[sensors.psi1].noise_std: ", ">= 0", "got -1")]),
    ("deg on a non-angle", "", RIG + "[sensors.hook_x]\nnoise_std_deg = 1\n",
     [("[sensors.hook_x].noise_std_deg: ", "'hook_x' is not an angle")]),
    ("deg on a tension", "", RIG + "[sensors.tension_meas_1]\nbias_deg = 1\n",
     [("[sensors.tension_meas_1].bias_deg: ", "'tension_meas_1' is not an angle")]),
    ("noise negative", "", RIG + "[sensors.theta1]\nnoise_std = -1\n",
     [("[sensors.theta1].noise_std: ", ">= 0", "got -1")]),
    ("noise_deg negative", "", RIG + "[sensors.theta1]\nnoise_std_deg = -1\n",
     [("[sensors.theta1].noise_std_deg: ", ">= 0", "got -1")]),
    ("quantization negative", "", RIG + "[sensors.theta1]\nquantization = -1\n",
     [("[sensors.theta1].quantization: ", ">= 0", "got -1")]),
    ("quantization_deg negative", "", RIG + "[sensors.psi1]\nquantization_deg = -0.5\n",
     [("[sensors.psi1].quantization_deg: ", ">= 0", "got -0.5")]),
    ("noise and noise_deg", "", RIG + "[sensors.theta1]\nnoise_std = 1\nnoise_std_deg = 1\n",
     [("[sensors.theta1].noise_std: ", "not both")]),
    ("quantization and _deg", "",
     RIG + "[sensors.theta2]\nquantization = 1\nquantization_deg = 1\n",
     [("[sensors.theta2].quantization: ", "not both")]),
    ("delay the whole run", "", RIG + "[sensors.theta1]\ndelay_s = 2.0\n",
     [("[sensors.theta1].delay_s: 2.0 s is not shorter than the run (2.0 s)",
      "controller would never see this sensor$")]),
    ("delay not whole", "", RIG + "[sensors.theta1]\ndelay_s = 0.015\n",
     [("[sensors.theta1].delay_s: ", "0.015 s", "whole number of 0.01 s steps")]),
    ("delay negative", "", RIG + "[sensors.theta1]\ndelay_s = -0.01\n",
     [("[sensors.theta1].delay_s: ", ">= 0", "got -0.01")]),
    ("sensor unknown key", "", RIG + "[sensors.theta1]\nwhatever = 1\n",
     [("[sensors.theta1].whatever: ", "unknown key")]),
    # ---- [[events]] ----
    ("events not an array",
      "events = 3\n", None, [("events: must be an array of tables ([[events]])$",)]),
    ("event not a table", "events = [3]\n", None, [("[[events]] #1: ", "must be a table")]),
    ("event unknown key", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.K"\n'
     "value = 1.0\nfoo = 1\n", [("[[events]] #1: foo: ", "unknown key")]),
    ("event time negative", "", RIG + '[[events]]\ntime = -1.0\ntarget = "controller.K"\n'
     "value = 1.0\n", [("[[events]] #1: time: ", ">= 0", "got -1.0")]),
    ("event time bool", "", RIG + '[[events]]\ntime = true\ntarget = "controller.K"\n'
     "value = 1.0\n", [("[[events]] #1: time: ", ">= 0", "got True")]),
    ("event time missing", "", RIG + '[[events]]\ntarget = "controller.K"\nvalue = 1.0\n',
     [("[[events]] #1: time: ", "got None")]),
    ("event after the end", "", RIG + '[[events]]\ntime = 3.0\ntarget = "controller.K"\n'
     "value = 1.0\n", [("[[events]] #1: time: ", "3.0 s", "after the end", "(2.0 s)")]),
    ("event kind", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.K"\n'
     'value = 1.0\nkind = "other"\n', [("[[events]] #1: kind: ", "'parameter' or 'input'",
                                        "got 'other'")]),
    ("event target without a dot", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controllerK"\n'
     "value = 1.0\n", [("[[events]] #1: target: ", "'component.name'", "got 'controllerK'")]),
    ("event target two dots", "", RIG + '[[events]]\ntime = 1.0\ntarget = "a.b.c"\n'
     "value = 1.0\n", [("[[events]] #1: target: ", "'component.name'", "got 'a.b.c'")]),
    ("event value string", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.K"\n'
     'value = "x"\n', [("[[events]] #1: value: ", "must be a number", "got 'x'")]),
    ("event value bool", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.K"\n'
     "value = true\n", [("[[events]] #1: value: ", "must be a number", "got True")]),
    ("until on a parameter", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.K"\n'
     "value = 1.0\nuntil = 1.5\n", [("[[events]] #1: until: ", "kind = 'input'")]),
    ("until before time", "", RIG + '[[events]]\ntime = 1.0\ntarget = "crane.roll"\n'
     'kind = "input"\nvalue = 1.0\nuntil = 1.0\n', [("[[events]] #1: until: ", "after time")]),
    ("until not finite", "", RIG + '[[events]]\ntime = 1.0\ntarget = "crane.roll"\n'
     'kind = "input"\nvalue = 1.0\nuntil = inf\n', [("[[events]] #1: until: ", "after time")]),
    ("event unknown input", "", RIG + '[[events]]\ntime = 1.0\ntarget = "crane.theta1_meas"\n'
     'kind = "input"\nvalue = 1.0\n', [("[[events]] #1: target: ", "crane.theta1_meas = 1.0",
                                        "no input 'theta1_meas'")]),
    ("event out of range", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.B"\n'
     "value = -1.0\n", [("[[events]] #1: value: ", "controller.B = -1.0",
                         "-1 is outside [0, 1e+09]")]),
    ("event on a fixed parameter", "", RIG + '[[events]]\ntime = 1.0\n'
     "target = 'controller.delta_1'\nvalue = 5.0\n",
     [("[[events]] #1: target: controller.delta_1 = 5.0: ", "(tunable ones: B, K, mode, ")]),
    ("second event numbered 2", "", RIG + '[[events]]\ntime = 1.0\ntarget = "controller.K"\n'
     'value = 1.0\n[[events]]\ntime = 1.0\ntarget = "controller.K"\nvalue = "x"\n',
     [("[[events]] #2: value: ", "got 'x'")]),
    # a refused event does not end the checking: every one after it is checked too
    ("every event is checked", "events = [3, {time = -1.0, target = 'controller.K', value = 1.0},"
     " {time = 1.0, target = 'controller.K', value = 1.0, kind = 'x'},"
     " {time = 1.0, target = 'controllerK', value = 1.0},"
     " {time = 1.0, target = 'controller.K', value = 'x'},"
     " {time = 1.0, target = 'controller.B', value = -1.0},"
     " {time = 1.0, target = 'controller.B', value = -2.0}]\n", None,
     [("[[events]] #1: must be a table$",), ("[[events]] #2: time: ", "got -1.0"),
      ("[[events]] #3: kind: ", "got 'x'"), ("[[events]] #4: target: ", "got 'controllerK'"),
      ("[[events]] #5: value: ", "got 'x'"), ("[[events]] #6: value: ", "controller.B = -1.0"),
      ("[[events]] #7: value: ", "controller.B = -2.0")]),
    # the relations are checked against the controller's set-up values, so not while its
    # parameters are refused (nothing to check the events' values against)
    ("event relations wait for a valid controller", "", RIG + "[controller.params]\nK = inf\n"
     "[[events]]\ntime = 1.0\ntarget = 'controller.nftsmc_alpha'\nvalue = 1.2\n"
     "[[events]]\ntime = 1.5\ntarget = 'controller.nftsmc_beta'\nvalue = 1.3\n",
     [("[controller.params].K: must be a finite number, got inf$",)]),
    # ---- [[checks]] ----
    ("checks not an array",
      "checks = 1\n", None, [("checks: must be an array of tables ([[checks]])$",)]),
    ("check not a table", "checks = [1]\n", None, [("[[checks]] #1: ", "needs a 'metric'")]),
    ("check metric not a string", "", RIG + "[[checks]]\nmetric = 1\nmax = 1\n",
     [("[[checks]] #1: ", "needs a 'metric'")]),
    ("check without bounds", "", RIG + '[[checks]]\nmetric = "x"\n',
     [("[[checks]] #1: ", "needs 'min' or 'max'")]),
    ("check unknown metric", "", RIG + '[[checks]]\nmetric = "nope"\nmax = 1\n',
     [("[[checks]] #1: metric: ", "'nope'", "not a number in metrics.json")]),
    ("check unknown key", "", RIG + '[[checks]]\nmetric = "angles_deg.theta1.amplitude"\n'
     "max = 1\nextra = 2\n", [("[[checks]] #1: extra: ", "unknown key")]),
    ("check bounds not finite", "", RIG + '[[checks]]\nmetric = "angles_deg.theta1.amplitude"\n'
     'min = "a"\nmax = inf\n', [("[[checks]] #1: min: ", "finite number", "got 'a'"),
                                ("[[checks]] #1: max: ", "finite number", "got inf")]),
    ("check min above max", "", RIG + '[[checks]]\nmetric = "angles_deg.theta1.amplitude"\n'
     "min = 2\nmax = 1\n", [("[[checks]] #1: min: ", "2 is above max 1")]),
    ("every check is checked", "checks = [1, {metric = 'x'}, {metric = 'nope', max = 1}]\n",
     None, [("[[checks]] #1: ", "needs a 'metric'"), ("[[checks]] #2: ", "needs 'min' or 'max'"),
            ("[[checks]] #3: metric: ", "'nope'")]),
    ("second check numbered 2", "", RIG + '[[checks]]\nmetric = "angles_deg.theta1.amplitude"\n'
     'max = 1\n[[checks]]\nmetric = "x"\n', [("[[checks]] #2: ", "needs 'min' or 'max'")]),
    # ---- [[connections]] ----
    ("connections not an array", "connections = 1\n", None,
     [("connections: must be an array of tables ([[connections]])$",)]),
    ("connection not a table", "connections = [1]\n", None,
     [("[[connections]] #1: ", "exactly 'source' and 'target'")]),
    ("connection extra key", "", RIG + '[[connections]]\nsource = "ship.roll"\n'
     'target = "crane.roll"\nvia = 1\n', [("[[connections]] #1: ", "exactly 'source'")]),
    ("connection without target", "", RIG + '[[connections]]\nsource = "a.b"\n',
     [("[[connections]] #1: ", "must be strings 'component.port'")]),
    ("connection source not a string", "", RIG + '[[connections]]\nsource = 1\n'
     'target = "crane.roll"\n', [("[[connections]] #1: ", "must be strings")]),
    ("input with two drivers", "", RIG + '[[connections]]\nsource = "ship.roll"\n'
     'target = "crane.roll"\n[[connections]]\nsource = "ship.pitch"\ntarget = "crane.roll"\n',
     [("[[connections]] #2: ", "'crane.roll' already has a driver (connection #1)")]),
    ("unknown ports", "", RIG + '[[connections]]\nsource = "boat.roll"\ntarget = "crane.rol"\n',
     [("connection target 'crane.rol': ", "crane has no input 'rol'", "'roll'"),
      ("connection source 'boat.roll': ", "unknown component 'boat'")]),
    ("unknown output", "", RIG + '[[connections]]\nsource = "ship.rolll"\ntarget = "nope.x"\n',
     [("connection target 'nope.x': ", "unknown component 'nope'"),
      ("connection source 'ship.rolll': ", "ship has no output 'rolll'", "'roll'")]),
    ("dotted ports", "", RIG + '[[connections]]\nsource = "ship.roll.y"\n'
     'target = "crane.pitch"\n[[connections]]\nsource = "ship.roll"\ntarget = "crane.roll.x"\n',
     [("connection source 'ship.roll.y': ship has no output 'roll.y'", "'roll'"),
      ("connection target 'crane.roll.x': crane has no input 'roll.x'", "'roll'")]),
    ("every connection is checked", "connections = [1, {source = 1, target = 'crane.roll'},"
     " {source = 'ship.roll', target = 'crane.pitch'},"
     " {source = 'ship.pitch', target = 'crane.pitch'},"
     " {source = 'ship.roll', target = 'crane.rol'}]\n", None,
     [("[[connections]] #1: ", "exactly 'source' and 'target'"),
      ("[[connections]] #2: ", "must be strings"),
      ("[[connections]] #4: ", "'crane.pitch' already has a driver (connection #3)"),
      ("connection target 'crane.rol': ", "crane has no input 'rol'")]),
    ("disconnecting an unknown input", "", RIG + '[[connections]]\nsource = ""\n'
     'target = "crane.tension_cmd_5"\n',
     [("disconnected target 'crane.tension_cmd_5': crane has no input 'tension_cmd_5'",)]),
    ("tension command disconnected", "", RIG + '[[connections]]\nsource = ""\n'
     'target = "crane.tension_cmd_2"\n',
     [("crane.tension_cmd_2: not connected and has no start value",
      "(connect it, or set [plant] taglines = false)$")]),
    # ---- [ship] ----
    ("irregular key in a regular sea", "", RIG + "[ship]\nhs_m = 1\n",
     [("[ship].hs_m: belongs to an irregular sea: set spectrum = 'jonswap' or ",
      "'pierson_moskowitz' (or remove it for a regular sea)$")]),
    ("unknown preset", "", RIG + '[ship]\npreset = "storm"\n',
     [("[ship].preset: ", "'calm'", "'rig_condition_2'", "got 'storm'")]),
    ("regular period zero", "", RIG + "[ship]\nroll_period = 0\n",
     [("[ship].roll_period: ", "> 0", "got 0")]),
    ("regular amplitude beyond ShipMotion's range", "", RIG + "[ship]\nroll_amplitude_deg = 91\n",
     [("[ship].roll_amplitude_deg: 91 deg is outside [0, 90] deg", "(ShipMotion's range)$")]),
    ("regular amplitude not a number", "", RIG + "[ship]\nroll_amplitude_deg = 'x'\n",
     [("[ship].roll_amplitude_deg: ", "must be a number")]),
    ("unknown ship key", "", RIG + "[ship]\nroll = 1\n", [("[ship].roll: ", "unknown key")]),
    ("regular keys in an irregular sea", "", RIG + '[ship]\nspectrum = "pierson_moskowitz"\n'
     'hs_m = 2.0\ntp_s = 8.0\nheading_deg = 10.0\npreset = "calm"\nroll_period = 8.0\n',
     [("[ship].preset: a preset is a regular sea; with spectrum = 'pierson_moskowitz' the "
       "motion comes from the spectrum and the RAOs (remove it, or remove spectrum)$",),
      ("[ship].roll_period: a regular-sea field; with spectrum = 'pierson_moskowitz' the "
       "motion comes from the spectrum and the RAOs (remove it, or remove spectrum)$",)]),
    ("heading 360", "", RIG + '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\n'
     "heading_deg = 360.0\n", [("[ship].heading_deg: ", "[0, 360) deg", "got 360")]),
    ("gamma with pierson moskowitz", "", RIG + '[ship]\nspectrum = "pierson_moskowitz"\n'
     "hs_m = 2.0\ntp_s = 8.0\nheading_deg = 10.0\ngamma = 1.0\n",
     [("[ship].gamma: Pierson-Moskowitz is JONSWAP with gamma = 1: remove gamma, or use",
      "spectrum = 'jonswap'$")]),
    ("gamma nan", "", RIG + '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\n'
     "heading_deg = 10.0\ngamma = nan\n", [("[ship].gamma: ", "finite", "got nan")]),
    ("gamma above 10", "", RIG + '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\n'
     "heading_deg = 10.0\ngamma = 10.5\n", [("[ship].gamma: ", "[1, 10]", "got 10.5")]),
    ("raos not a string", "", RIG + '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\n'
     "heading_deg = 10.0\nraos = 3\n", [("[ship].raos: ", "must be a string, got 3")]),
    ("raos empty", "", RIG + '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\n'
     'heading_deg = 10.0\nraos = ""\n',
     [("[ship].raos: must name a raos.csv file (or leave raos out: the default RAOs)$",)]),
    ("unknown spectrum", "", RIG + '[ship]\nspectrum = "jonsw"\nhs_m = 2.0\ntp_s = 8.0\n'
     "heading_deg = 10.0\n", [("[ship].spectrum: ", "'jonswap'", "got 'jonsw'")]),
    ("n_components above 1024", "", RIG + '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\n'
     "tp_s = 8.0\nheading_deg = 10.0\nn_components = 1025\n",
     [("[ship].n_components: ", "[1, 1024]", "got 1025")]),
    # ---- the top level and the name ----
    ("unknown top key", "colour = 1\n", None, [("colour: ", "unknown key")]),
    ("name not a string", "name = 3\n", None, [("name: ", "must be a string", "got 3")]),
    ("paper_ref not a string", "paper_ref = 4\n", None, [("paper_ref: must be a string, got 4$",)]),
    ("description not a string", "description = 1979-05-27\n", None,
     [("description: must be a string, got datetime.date(1979, 5, 27)$",)]),
    ("bad name", 'name = "a/b"\n', None, [("name: ", "'a/b'")]),
]  # fmt: skip


@pytest.mark.parametrize("top,body,wanted", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_each_problem_names_its_key_and_value(tmp_path, fmu_dir, top, body, wanted):
    """One problem (or the listed ones), each at its [table].key with the value and bound."""
    base = RIG
    if body is None:  # the case is in `top`, over the plain rig scenario
        body = ""
    elif body.startswith("[time]"):  # the case replaces [time] (and the rest)
        base = ""
    elif body.startswith(RIG):
        body = body[len(RIG) :]
    body = body.replace("{fmus}", str(fmu_dir))
    found = problems_of(tmp_path, fmu_dir, body, top, base)
    dirs = str(tmp_path)
    expect(found, *[tuple(p.replace("{dir}", dirs) for p in w) for w in wanted])
