"""The Python package against the C++ command line and against physics (docs/python.md).

Run by ctest (tests/CMakeLists.txt) with Debian's interpreter, the package of the build on PYTHONPATH and the
command line in $SOFTANKLE:
    PYTHONPATH=build/ci/python SOFTANKLE=build/ci/softankle /usr/bin/python3 -m pytest tests/python
"""
import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import softankle as sa

CLI = os.environ.get("SOFTANKLE", "")
ROOT = Path(__file__).resolve().parents[2]


def cli(*args, check=True):
    assert CLI, "set SOFTANKLE to the softankle binary"
    r = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, stdin=subprocess.DEVNULL)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def poses(n, seed=1, span=0.3):
    return np.random.default_rng(seed).uniform(-span, span, (n, 2))


# ---- kinematics against the command line ------------------------------------------------------------------------
@pytest.mark.parametrize("theta_deg,phi_deg", [(0.0, 0.0), (5.7, -3.2), (-12.0, 9.5)])
def test_ik_is_the_command_lines(theta_deg, phi_deg):
    j = json.loads(cli("ik", "--theta-deg", theta_deg, "--phi-deg", phi_deg, "--json").stdout)
    p = sa.ik(theta_deg * np.pi / 180.0, phi_deg * np.pi / 180.0)  # deg2rad as in core/types.hpp
    for key in ("wire_length_m", "actuator_mm", "contraction_pct", "jacobian_m_per_rad"):
        np.testing.assert_array_equal(getattr(p, key), np.array(j[key]), err_msg=key)
    assert p.tension_feasible == j["tension_feasible"]


def test_fk_is_the_command_lines_and_inverts_ik():
    q = np.array([0.12, -0.07])
    a = sa.ik(q).actuator_mm
    j = json.loads(cli("fk", "--actuator-mm", *a, "--json").stdout)
    r = sa.fk(a)
    assert r.converged
    assert r.theta_deg == pytest.approx(j["theta_deg"], abs=1e-12)
    assert r.phi_deg == pytest.approx(j["phi_deg"], abs=1e-12)
    assert r.iterations == j["iterations"]
    np.testing.assert_allclose(r.q_rad, q, atol=1e-9)


def test_one_pose_and_many_poses_agree_in_value_shape_and_dtype():
    q = poses(50)
    many = sa.ik(q)
    assert many.wire_length_m.shape == (50, 3) and many.jacobian_m_per_rad.shape == (50, 3, 2)
    assert many.wire_length_m.dtype == np.float64 and many.tension_feasible.dtype == np.bool_
    for i in (0, 17, 49):
        one = sa.ik(q[i])
        assert one.actuator_mm.shape == (3,) and isinstance(one.tension_feasible, bool)
        np.testing.assert_array_equal(one.actuator_mm, many.actuator_mm[i])
        np.testing.assert_array_equal(one.jacobian_m_per_rad, many.jacobian_m_per_rad[i])
    # theta and phi as two 1-D arrays are the same poses
    np.testing.assert_array_equal(sa.ik(q[:, 0], q[:, 1]).actuator_mm, many.actuator_mm)
    np.testing.assert_array_equal(sa.wire_jacobian(q), many.jacobian_m_per_rad)
    back = sa.fk(many.actuator_mm)
    assert back.q_rad.shape == (50, 2) and back.converged.all()
    np.testing.assert_allclose(back.q_rad, q, atol=1e-9)
    assert sa.mass_matrix(q).shape == (50, 2, 2) and sa.gravity(q).shape == (50, 2)
    assert sa.forward_dynamics(q, q, q).shape == (50, 2) and sa.coriolis(q, q).shape == (50, 2, 2)


def test_the_wire_jacobian_is_the_derivative_of_the_wire_lengths():
    h = 1e-6
    for q in poses(5, seed=3):
        J = sa.wire_jacobian(q)
        for j in range(2):
            dq = np.zeros(2)
            dq[j] = h
            fd = (sa.ik(q + dq).wire_length_m - sa.ik(q - dq).wire_length_m) / (2 * h)
            np.testing.assert_allclose(J[:, j], fd, atol=1e-8)


def test_bad_shapes_are_refused_with_the_shape_named():
    with pytest.raises(ValueError, match=r"shape \(2,\) or \(N, 2\)"):
        sa.ik(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="qd must have the shape of q"):
        sa.coriolis(np.zeros((4, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"\(3,\) or \(N, 3\)"):
        sa.fk([1.0, 2.0])


# ---- dynamics by physics ----------------------------------------------------------------------------------------
def test_the_mass_matrix_is_symmetric_positive_definite():
    M = sa.mass_matrix(poses(200, seed=4))
    np.testing.assert_allclose(M, np.transpose(M, (0, 2, 1)), atol=1e-15)
    assert (np.linalg.eigvalsh(M) > 0).all()


def test_gravity_is_the_gradient_of_the_potential_energy():
    h = 1e-6
    zero = np.zeros(2)
    for q in poses(5, seed=5):
        fd = [(sa.energy(q + e * h, zero)[1] - sa.energy(q - e * h, zero)[1]) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(sa.gravity(q), fd, atol=1e-7)


def test_forward_dynamics_solves_the_equation_of_motion_and_mdot_minus_2c_is_skew():
    rng = np.random.default_rng(6)
    q, qd, tau = poses(20, seed=6), rng.normal(size=(20, 2)), rng.normal(size=(20, 2))
    qdd = sa.forward_dynamics(q, qd, tau)
    M, C, G = sa.mass_matrix(q), sa.coriolis(q, qd), sa.gravity(q)
    lhs = np.einsum("nij,nj->ni", M, qdd) + np.einsum("nij,nj->ni", C, qd) + G
    np.testing.assert_allclose(lhs, tau, atol=1e-10)
    h = 1e-6
    for i in range(3):
        Mdot = (sa.mass_matrix(q[i] + h * qd[i]) - sa.mass_matrix(q[i] - h * qd[i])) / (2 * h)
        S = Mdot - 2 * C[i]
        np.testing.assert_allclose(S, -S.T, atol=1e-7)


# ---- runs against the command line ------------------------------------------------------------------------------
def test_a_run_is_bit_identical_to_simulate_json(tmp_path):
    scenario = ROOT / "scenarios" / "step.yaml"
    r = cli("simulate", scenario, "--controller", "abs-smc", "--seed", 7, "--out", tmp_path / "cli", "--json",
            "--quiet")
    expected = json.loads(r.stdout)
    got = sa.simulate(str(scenario), controller="abs-smc", seed=7)
    assert got.metrics == expected["metrics"]
    assert got.metrics["angle_rmsd_deg"][0] > 0
    assert got.summary["cycles"] == expected["cycles"] and got.completed
    log = got.log
    assert len(log["t_s"]) == got.summary["cycles"] and log["q_rad"].shape == (len(log["t_s"]), 2)
    assert log["cycle"].dtype == np.int64 and log["p_pa"].shape[1] == 3
    assert (np.diff(log["t_s"]) > 0).all()
    # the controller drove the robot up to the duration; the protective stop (ramp, vent) follows it
    assert log["controlled"][log["t_s"] < got.summary["duration_s"] - 0.01].all() and not log["controlled"][-1]
    # the measured angles are the true ones plus sensor noise of a few hundredths of a degree
    assert np.abs(np.degrees(log["q_rad"] - log["q_true_rad"])).max() < 0.2


def test_overrides_are_the_command_lines_set(tmp_path):
    scenario = ROOT / "scenarios" / "step.yaml"
    sets = {"truth.mass_scale": 1.4, "controller.gains.k1": [7.0, 7.0], "scenario.duration_s": 14}
    args = []
    for k, v in sets.items():
        args += ["--set", f"{k}={json.dumps(v)}"]
    r = cli("simulate", scenario, "--controller", "bs-smc", "--out", tmp_path, "--json", "--quiet", *args)
    expected = json.loads(r.stdout)
    got = sa.simulate(str(scenario), controller="bs-smc", overrides=sets, keep_log=False)
    assert got.metrics == expected["metrics"] and got.log == {}
    assert got.summary["duration_s"] == 14
    plain = sa.simulate(str(scenario), controller="bs-smc", overrides={"scenario.duration_s": 14}, keep_log=False)
    assert plain.metrics != got.metrics  # a heavier true robot and another gain change the run
    cfg = sa.load_controller_config("bs-smc", overrides={"gains.k1": [7.0, 7.5]})
    np.testing.assert_array_equal(cfg.gains["k1"], [7.0, 7.5])
    np.testing.assert_array_equal(sa.load_controller_config("bs-smc").gains["k1"], [6.0, 6.0])


def test_a_dict_scenario_and_a_dict_controller_give_the_files_run():
    import yaml  # Debian's python3-yaml (scripts/install-deps.sh)
    sc = yaml.safe_load((ROOT / "scenarios" / "step.yaml").read_text())
    ctrl = yaml.safe_load((ROOT / "config" / "controllers" / "bs-smc.yaml").read_text())
    from_files = sa.simulate("step", controller="bs-smc", keep_log=False)
    from_dicts = sa.simulate(sc, controller="bs-smc", controller_config=ctrl, keep_log=False)
    assert from_dicts.metrics == from_files.metrics


# ---- errors -----------------------------------------------------------------------------------------------------
def test_bad_configuration_raises_error_with_every_problem():
    with pytest.raises(sa.ConfigError) as e:
        sa.load_truth(overrides={"mass_scale": -1, "muscle_spread": 3})
    keys = sorted(p["key"] for p in e.value.problems)
    assert keys == ["mass_scale", "muscle_spread"]
    assert "expected a number in (0, 10] (set by an override)" in str(e.value)
    assert isinstance(e.value, sa.Error) and isinstance(e.value, ValueError)
    with pytest.raises(sa.Error, match="did you mean mass_scale"):
        sa.load_truth({"mass_scal": 1.0})


def test_an_error_has_the_command_lines_text(tmp_path):
    r = cli("simulate", ROOT / "scenarios" / "step.yaml", "--controller", "bs-smc", "--out", tmp_path, "--quiet",
            "--set", "robot.valve.time_constant_s=[1, 2]", check=False)
    assert r.returncode == 2
    with pytest.raises(sa.Error) as e:
        sa.simulate("step", controller="bs-smc", overrides={"robot.valve.time_constant_s": [1, 2]})
    assert r.stderr.strip() == "error: " + str(e.value)
    with pytest.raises(sa.Error, match="not a shipped scenario"):
        sa.simulate("no-such-scenario")
    with pytest.raises(sa.Error, match="the document one of scenario, robot"):
        sa.simulate("step", controller="bs-smc", overrides={"trut.mass_scale": 1})


# ---- the simulated robot and a controller in a Python loop ------------------------------------------------------
def test_the_simulated_robot_is_deterministic_by_seed():
    def trace(seed):
        robot = sa.SimRobot(seed=seed)
        out = []
        for k in range(200):
            robot.step([2.0 + 0.5 * np.sin(k / 20), 1.5, 1.5])
            out.append(robot.measure().angles_rad)
        return np.array(out)
    a, b, c = trace(3), trace(3), trace(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_controller_stepped_from_python_holds_a_pose():
    robot = sa.SimRobot()
    ctrl = sa.make_controller("bs-smc")
    m = robot.measure()
    ctrl.reset(m)
    target = np.radians([5.0, -4.0])
    ref = sa.Reference(target)
    for _ in range(3000):
        out, status = ctrl.step(m, ref, robot.period_s)
        robot.step(out.voltage_v, out.vent)
        m = robot.measure()
    assert status == "ok" and out.voltage_v.shape == (3,)
    # from 6.4 deg away to within 0.7 deg (BS-SMC keeps a small steady error on the true robot's unmodelled effects)
    np.testing.assert_allclose(np.degrees(robot.true_state()["q_rad"]), [5.0, -4.0], atol=0.7)
    assert np.isfinite(out.tau_d_hat).all() and (out.pressure_cmd_pa > 0).all()


# ---- the GIL, reproduce ----------------------------------------------------------------------------------------
def test_a_run_releases_the_gil():
    """While one thread is inside simulate(), another Python thread keeps running."""
    ticks = [0]
    running = threading.Event()
    stop = threading.Event()

    def count():
        running.set()
        while not stop.is_set():
            ticks[0] += 1
    t = threading.Thread(target=count)
    t.start()
    running.wait()
    start = ticks[0]
    t0 = time.perf_counter()
    sa.simulate("step", controller="abs-smc", keep_log=False)
    inside = ticks[0] - start
    wall = time.perf_counter() - t0
    stop.set()
    t.join()
    # Held, the GIL would let the counter run only at the call's edges; released, it counts the whole call through.
    assert inside > 1000, f"{inside} ticks in {wall:.3f} s"


def test_reproduce_returns_the_summary_the_command_line_writes(tmp_path):
    cli("reproduce", "--out", tmp_path / "cli", "--experiments", "step", "--controllers", "bs-smc",
        "--no-figures", "--no-logs", "--quiet")
    expected = json.loads((tmp_path / "cli" / "summary.json").read_text())
    got = sa.reproduce(experiments=["step"], controllers=["bs-smc"])
    def runs(summary):  # every figure of every run; the log's path differs
        return [{k: v for k, v in r.items() if k != "log"} for r in summary["runs"]]
    assert runs(got) == runs(expected) and got["step"] == expected["step"]
    assert got["step"] and len(got["runs"]) == 1
    with pytest.raises(sa.Error, match="one of step, sine-no-subject"):
        sa.reproduce(experiments=["stairs"])


def test_reproduce_over_the_shipped_calibration_gives_the_command_lines_intervals(tmp_path):
    short = ["--experiments", "sine-no-subject", "--controllers", "bs-smc", "--periods", "1", "--frequency-hz", "0.25"]
    cli("reproduce", "--out", tmp_path / "cli", *short, "--no-figures", "--no-logs", "--quiet", "--uncertainty")
    expected = json.loads((tmp_path / "cli" / "summary.json").read_text())
    got = sa.reproduce(experiments=["sine-no-subject"], controllers=["bs-smc"], periods=1, frequency_hz=0.25,
                       uncertainty=True)
    t = got["table7"]["bs-smc"]["no_subject"]
    assert t["me_pct_interval"] == expected["table7"]["bs-smc"]["no_subject"]["me_pct_interval"]
    assert t["me_pct_interval"]["p05"] < t["me_pct_interval"]["p95"]
    assert got["uncertainty"]["robots"] >= 20 and got["uncertainty"]["controllers"]["bs-smc"]["of"] == 10
    plain = sa.reproduce(experiments=["sine-no-subject"], controllers=["bs-smc"], periods=1, frequency_hz=0.25)
    assert "me_pct_interval" not in plain["table7"]["bs-smc"]["no_subject"] and "uncertainty" not in plain
    assert plain["table7"]["bs-smc"]["no_subject"]["me_pct"] == t["me_pct"]
    with pytest.raises(sa.Error, match="sample.json"):
        sa.reproduce(experiments=["sine-no-subject"], uncertainty=tmp_path / "nowhere")


def test_calibrate_from_python_is_the_command_lines(tmp_path):
    # A small calibration over two of the ranges (a file of the uncertainty form), short runs: the same robots,
    # discrepancies and sample as the command's.
    ranges = tmp_path / "ranges.yaml"
    ranges.write_text("parameters:\n"
                      "  - {key: truth.mass_scale, from: 1.05, to: 1.25, source: the platform's fixings}\n"
                      "  - {key: robot.effects.muscle_damping_ns_per_m, from: 120, to: 250, scale: log, unit: N s/m,"
                      " source: the sleeves}\n")
    expected = json.loads(cli("calibrate", "--sets", 10, "--accept", 0.5, "--periods", 1, "--seed", 3, "--ranges",
                              ranges, "--out", tmp_path / "cli", "--json", "--quiet").stdout)
    got = sa.calibrate(tmp_path / "py", sets=10, accept=0.5, periods=1, seed=3, ranges=ranges, jobs=2)
    def robots(c):  # every drawn robot's values, seed and discrepancy; the wall time and the folder differ
        return [(s["values"], s["seed"], s["discrepancy"]) for s in c["sets"]]
    assert robots(got) == robots(expected) and got["accepted"] == expected["accepted"]
    assert [p["key"] for p in got["parameters"]] == ["truth.mass_scale", "robot.effects.muscle_damping_ns_per_m"]
    sample = json.loads((tmp_path / "py" / "sample.json").read_text())
    assert got["sample"] == sample and len(sample["robots"]) == len(got["accepted"]) >= 5
    assert got["report"] == str(tmp_path / "py" / "report.md") and Path(got["report"]).is_file()
    for s in got["sets"]:  # inside the ranges, the log-scale one too
        v = s["values"]
        assert 1.05 <= v["truth.mass_scale"] <= 1.25 and 120 <= v["robot.effects.muscle_damping_ns_per_m"] <= 250
    shipped = sa.uncertain_parameters()
    assert len(shipped) >= 8 and all(p["source"] for p in shipped)
    assert {p["scale"] for p in shipped} == {"uniform", "log"}
    assert sa.uncertain_parameters(ranges)[1] == {"key": "robot.effects.muscle_damping_ns_per_m", "from": 120.0,
                                                  "to": 250.0, "scale": "log", "repeat": 1, "unit": "N s/m",
                                                  "source": "the sleeves"}
    with pytest.raises(sa.Error, match="--sets"):
        sa.calibrate(sets=3)
    ranges.write_text("parameters:\n  - {key: truth.mass_scale, from: 1.3, to: 1.0, source: x}\n")
    with pytest.raises(sa.Error, match=r"parameters\[0\]\.to"):
        sa.calibrate(ranges=ranges)


# ---- the stubs and the examples ---------------------------------------------------------------------------------
def test_the_stubs_name_every_public_name():
    stub = (Path(sa.__file__).parent / "__init__.pyi").read_text()
    missing = [n for n in sa.__all__ if f" {n}" not in stub and f"\n{n}" not in stub]
    assert not missing, missing


@pytest.mark.parametrize("example", ["tracking", "seed_study", "gain_scan"])
def test_the_examples_run_to_the_end(example, tmp_path):
    r = subprocess.run(["/usr/bin/python3", str(ROOT / "examples" / "python" / f"{example}.py"), "--quick", "--out",
                        str(tmp_path)], capture_output=True, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr
    pngs = list(tmp_path.glob("*.png"))
    assert pngs and all(p.stat().st_size > 10000 for p in pngs), r.stdout


def test_cmake_install_puts_a_package_that_finds_its_shipped_files(tmp_path):
    """cmake --install: the package under lib/python3.X/dist-packages, imported from there, finds share/softankle."""
    build = Path(sa.__file__).resolve().parents[2]  # <build>/python/softankle/__init__.py
    r = subprocess.run(["cmake", "--install", str(build), "--prefix", str(tmp_path), "--component", "Unspecified"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    site = next(tmp_path.glob("lib/python3.*/dist-packages"))
    code = ("import softankle, sys; print(softankle.__file__); print(softankle._installed_share()); "
            "print(softankle.ik(0.1, 0.0).actuator_mm[1])")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SOFTANKLE_CONFIG_DIR")}
    out = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         env=dict(env, PYTHONPATH=str(site)))
    assert out.returncode == 0, out.stderr
    file, share, a2 = out.stdout.split()
    assert file.startswith(str(site)) and share == str(tmp_path / "share" / "softankle")
    assert (Path(share) / "config" / "robot.yaml").is_file()
    assert float(a2) == sa.ik(0.1, 0.0).actuator_mm[1]


# ---- the session layer ------------------------------------------------------------------------------------------
def test_patients_and_sessions_from_python_are_the_command_lines(tmp_path):
    from softankle import session
    data = tmp_path / "clinic"
    stored = session.add_patient("P-7", data_dir=data, side="left", mass_kg=64, height_m=1.68,
                                 limit_inversion_deg=20, notes="trial")
    assert stored["side"] == "left" and stored["limit_inversion_deg"] == 20
    shown = json.loads(cli("patient", "show", "P-7", "--data", data, "--json").stdout)
    assert shown["mass_kg"] == 64 and shown["side"] == "left" and shown["notes"] == "trial"
    assert shown["limits"]["range_deg"]["inversion"] == 20
    assert [p["code"] for p in session.patients(data)] == ["P-7"]
    assert session.edit_patient("P-7", data_dir=data, mass_kg=66)["mass_kg"] == 66
    with pytest.raises(sa.Error, match="a patient with this code exists already"):
        session.add_patient("P-7", data_dir=data)
    with pytest.raises(sa.Error) as e:
        session.add_patient("P-8", data_dir=data, mass_kg=-3, heigth_m=1.7)
    assert "heigth_m: not a field of a patient" in str(e.value)
    # the same session by the command line and from Python, on the simulated patient, gives the same figures
    expected = json.loads(cli("session", "run", "passive-rom", "--patient", "P-7", "--data", data, "--fast",
                              "--repetitions", 1, "--json").stdout)
    got = session.run("passive-rom", "P-7", data_dir=data, repetitions=1)
    assert got["status"] == expected["status"] == "completed"
    assert got["metrics"] == expected["metrics"]
    record = session.patient("P-7", data_dir=data)
    assert len(record["sessions"]) == 2 and record["patient"]["code"] == "P-7"
    # its log, read back: as many rows as the loop ran, the text columns as text
    log = sa.read_log(got["log"])
    assert len(log["t_s"]) >= got["metrics"]["cycles"] and log["hw_state"][0] == "active"
    assert np.isfinite(log["theta_deg"]).all() and len(log["fault"]) == len(log["t_s"])
    rom = session.assess_rom("P-7", data_dir=data)
    assert rom["status"] == "completed" and set(rom["rom_deg"]) == {"dorsiflexion", "plantarflexion", "inversion",
                                                                   "eversion"}


def test_read_log_keeps_nan_for_empty_cells_and_leaves_out_a_cut_line(tmp_path):
    r = sa.simulate("step", controller="bs-smc", out_dir=tmp_path / "run", overrides={"scenario.duration_s": 11})
    path = tmp_path / "run" / "log.csv"
    full = sa.read_log(path)
    assert len(full["t_s"]) == r.summary["cycles"]
    np.testing.assert_allclose(full["theta_deg"], np.degrees(r.log["q_rad"][:, 0]), atol=1e-5)
    lines = path.read_text().splitlines(keepends=True)
    cut = tmp_path / "cut.csv"
    header = lines[0].split(",")
    row = lines[1].split(",")
    row[header.index("theta_true_deg")] = ""   # a real robot's log has no truth
    cut.write_text(lines[0] + ",".join(row) + "".join(lines[2:10]) + lines[10][:25])
    got = sa.read_log(cut)
    assert len(got["t_s"]) == 9 and np.isnan(got["theta_true_deg"][0]) and not np.isnan(got["theta_true_deg"][1])


def test_the_stubs_type_check_the_examples_and_catch_bad_calls(tmp_path):
    """mypy (Debian's python3-mypy) with the package's stubs: the examples pass; wrong calls are reported."""
    package = str(Path(sa.__file__).resolve().parents[1])
    env = dict(os.environ, MYPYPATH=package)
    args = ["/usr/bin/python3", "-m", "mypy", "--no-incremental", "--ignore-missing-imports",
            "--cache-dir", str(tmp_path / "cache")]
    ok = subprocess.run(args + [str(ROOT / "examples" / "python")], capture_output=True, text=True, env=env)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    bad = tmp_path / "bad.py"
    bad.write_text('import softankle\nsoftankle.simulate("step", controler="bs-smc")\n'
                   'n: int = softankle.ik(0.1, 0.0).actuator_mm\nsoftankle.session.run("passive-rom")\n')
    out = subprocess.run(args + [str(bad)], capture_output=True, text=True, env=env).stdout
    assert 'Unexpected keyword argument "controler"' in out
    assert "bad.py:3: error: Incompatible types in assignment" in out
    assert 'Missing positional argument "patient"' in out


def test_sweep_is_the_command_lines_sweep_json(tmp_path):
    cli("sweep", "--frequencies", "0.1,0.3", "--controllers", "bs-smc", "abs-smc", "--periods", 1, "--out", tmp_path,
        "--no-figures", "--quiet")
    expected = json.loads((tmp_path / "sweep.json").read_text())
    got = sa.sweep("0.1,0.3", controllers=["bs-smc", "abs-smc"], periods=1)
    assert got == expected
    assert [p["frequency_hz"] for p in got["points"]] == [0.1, 0.3, 0.1, 0.3]
    assert sa.sweep([0.1, 0.3], controllers=["bs-smc", "abs-smc"], periods=1) == got
    with pytest.raises(sa.Error, match="COUNT '1' must be an integer"):
        sa.sweep("0.1:0.5:1")


def test_a_study_from_python_is_the_command_lines(tmp_path):
    study = ROOT / "studies" / "gains-grid.yaml"
    cli("study", "run", study, "--out", tmp_path / "cli", "--quiet")
    got = sa.study(study, tmp_path / "py", jobs=2)
    assert got["tasks"] == 32 and got["ran"] == 32 and got["failed"] == 0
    assert Path(got["results"]).read_bytes() == (tmp_path / "cli" / "results.csv").read_bytes()
    t = got["table"]
    assert t["controller"][:2] == ["bs-smc", "bs-smc"] and t["angle_rmsd_deg[0]"].shape == (32,)
    assert sa.study(study, tmp_path / "py")["ran"] == 0  # a rerun runs nothing


def test_identify_from_python_is_the_command_lines(tmp_path):
    # The PRBS of the simulated robot, its first half fitted (the rest held out): the same JSON as the command's.
    cli("simulate", ROOT / "scenarios" / "ident-valve-prbs.yaml", "--out", tmp_path / "prbs", "--quiet")
    log = tmp_path / "prbs" / "log.csv"
    expected = json.loads(cli("identify", log, "--holdout", 0.5, "--out", tmp_path / "cli", "--json",
                              "--quiet").stdout)
    got = sa.identify(log, holdout=0.5, out_dir=tmp_path / "py", jobs=2)
    assert got["parameters"] == expected["parameters"]
    assert got["validation"]["signals"] == expected["validation"]["signals"]
    tc = got["parameters"]["valve.time_constant_s[2]"]
    assert tc["identifiable"] and tc["ci95"][0] <= tc["truth"] <= tc["ci95"][1]
    assert (tmp_path / "py" / "robot.yaml").is_file()
    assert sa.load_robot(tmp_path / "py" / "robot.yaml").valve_time_constants_s[2] == pytest.approx(tc["value"], rel=1e-5)
    with pytest.raises(sa.Error, match="--model"):
        sa.identify(log, model="torque")
    # The platform's fit takes the weighed platform; a mass out of range is named before any fit runs.
    with pytest.raises(sa.Error, match="--mass-kg"):
        sa.identify(log, model="muscle", mass_kg=500.0)
    with pytest.raises(sa.Error, match="com_mm"):
        sa.identify(log, model="muscle", com_mm=[1.0, 2.0])
