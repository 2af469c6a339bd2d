"""The command line: output shapes and exit codes of docs/cli.md."""

import json
import subprocess
import sys
import textwrap

import pytest

import hhv


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hhv", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=900)   # a guard against a hang only


def test_version():
    out = run("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"hhv {hhv.__version__}"


def test_check_bundled_specs_verdicts_name_their_method(specs_dir):
    out = run("check", "--format", "json", specs_dir.parent)
    assert out.returncode == 3, out.stderr  # unknowns remain: state properties
    report = json.loads(out.stdout)
    assert report["hhv_version"] == hhv.__version__
    assert set(report["summary"]) == {"proved", "violated", "unknown", "error", "approximate"}
    assert report["summary"]["error"] == 0 and report["summary"]["violated"] == 0
    keys = {"file", "system", "property", "verdict", "method", "time_s", "margin", "message",
            "witness"}
    for result in report["results"]:
        assert keys <= set(result)
        if result["method"].startswith("untimed product"):
            assert "untimed abstraction" in result["message"]
        elif result["method"].startswith("hybrid reachability"):
            # the mission's attitude and flapping: the enclosure's rounds do not close
            # (docs/attitude.md)
            assert result["verdict"] == "unknown"
            assert "did not close" in result["message"]
        else:
            assert result["method"].startswith("LMI")
            assert result["certificate"]["solver"] == "clarabel" or \
                result["certificate"]["solver"]["name"] == "clarabel"
    verdicts = {(r["system"], r["property"]): r["verdict"] for r in report["results"]}
    assert verdicts[("Mission", "task_order")] == "proved"
    assert verdicts[("Mission", "tasks_reachable")] == "proved"  # by a simulated run
    assert verdicts[("Formation", "consistent")] == "proved"
    assert verdicts[("Mission", "hover_in_wind")] == "proved"


def test_allow_unknown_exits_zero(specs_dir):
    assert run("check", "--allow-unknown", specs_dir).returncode == 0


def test_check_writes_the_report_file(specs_dir, tmp_path):
    target = tmp_path / "report.json"
    out = run("check", "--format", "json", "-o", target, specs_dir / "mission.hhv")
    assert out.returncode == 3 and out.stdout == ""
    assert json.loads(target.read_text())["summary"]["unknown"] == 1


def test_an_output_file_gets_the_mode_of_any_new_file(specs_dir, tmp_path):
    """-o writes through a temporary file (never half a file), whose mode mkstemp makes
    0600; the report gets 0666 less the umask, as a file opened for writing would."""
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    target = tmp_path / "model.json"
    assert run("show", "--format", "json", "-o", target, specs_dir / "plant.hhv").returncode == 0
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["model.json"]


@pytest.mark.parametrize("output, why", [("", "-o: the output path is empty"),
                                         (".", "cannot write .: it is a folder"),
                                         ("no/such/out.txt", "cannot write no/such/out.txt: no folder")])
def test_an_output_that_cannot_be_a_file_is_refused_before_the_check(specs_dir, tmp_path,
                                                                      output, why):
    """The message named a hidden temporary file, or said "Device or resource busy", and
    came after the whole check had run."""
    out = run("check", "-o", output, specs_dir / "mission.hhv", cwd=tmp_path)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith(f"hhv: error: {why}") and ".tmp" not in out.stderr
    assert list(tmp_path.iterdir()) == []


def test_an_output_through_a_symbolic_link_writes_the_file_it_names(specs_dir, tmp_path):
    (tmp_path / "link.json").symlink_to(tmp_path / "real.json")
    assert run("show", "--format", "json", "-o", tmp_path / "link.json",
               specs_dir / "plant.hhv").returncode == 0
    assert (tmp_path / "link.json").is_symlink()
    assert json.loads((tmp_path / "real.json").read_text())


def test_show_text_lists_the_tuple(specs_dir):
    out = run("show", specs_dir / "regulation.hhv")
    assert out.returncode == 0
    assert "automaton Regulation" in out.stdout and "E     vc -> pc on cmd_P" in out.stdout


def test_show_json_shape(specs_dir):
    out = run("show", "--format", "json", specs_dir / "mission.hhv")
    model = json.loads(out.stdout)
    assert set(model) == {"automata", "systems", "properties"}
    assert {"name", "modes", "initial_modes", "states", "inputs", "outputs",
            "edges"} <= set(model["automata"][0])
    assert model["systems"][0]["name"] == "Mission"
    assert model["systems"][0]["components"] == ["MissionSupervisor", "OfflinePlanner",
                                                 "Regulation"]
    assert {"name", "system", "kind"} == set(model["properties"][0])


@pytest.mark.parametrize("args", [("check", "no/such/path"), ("show",), ("frobnicate",),
                                  ("check", "--format", "xml", ".")])
def test_usage_errors_exit_2_without_traceback(args, tmp_path):
    out = run(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr


def test_check_of_an_invalid_file_exits_2_and_reports_error(tmp_path):
    bad = tmp_path / "bad.hhv"
    bad.write_text("automaton A {\n  state x [m];\n  mode m { flow { der(x) = y; } }\n"
                   "  initial m { x in point(0); }\n}\n")
    out = run("check", "--format", "json", tmp_path)
    assert out.returncode == 2
    assert f"{bad}:3:28: error[HHV010]: unknown name 'y'" in out.stderr
    result = json.loads(out.stdout)["results"][0]
    assert result["verdict"] == "error" and result["diagnostics"][0]["code"] == "HHV010"


def test_violated_beats_unknown_and_error_beats_violated():
    from hhv.check.verdict import Report, Result, Verdict

    def report(*verdicts):
        return Report([Result("f", "S", "p", v, "m", 0.0, "") for v in verdicts])

    assert report(Verdict.PROVED).exit_code() == 0
    assert report(Verdict.PROVED, Verdict.UNKNOWN).exit_code() == 3
    assert report(Verdict.UNKNOWN).exit_code(allow_unknown=True) == 0
    assert report(Verdict.UNKNOWN, Verdict.VIOLATED).exit_code() == 1
    assert report(Verdict.VIOLATED, Verdict.ERROR).exit_code() == 2


def test_unsupported_property_kinds_are_never_proved(tmp_path):
    from hhv.check.runner import check_file

    spec = tmp_path / "s.hhv"
    spec.write_text(textwrap.dedent("""\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0); }
        }
        automaton A2 {
          state y [m];
          mode n { flow { der(y) = 0; } }
          initial n { y in point(0); }
        }
        system S = A || A2;
        property trivially_true on S: always A.x < 1 [m];
        property bounded on S: always A.x < 1 [m] with { horizon = 1 [s]; };
        property also on S: never A.x > 5 [m];
        property reach on S: eventually A in m within 1 [s];
    """))
    results = check_file(spec)
    assert [r.verdict.value for r in results] == ["unknown", "proved", "unknown", "proved"]
    # reachability is bounded in time
    assert "horizon" in results[0].message and "horizon" in results[2].message
    assert "every initial mode" in results[3].message   # A starts in m


def test_a_bound_that_is_not_finite_is_null_in_json(tmp_path):
    """No invariant ellipsoid is found (the limit is too close to the disturbance's
    effect), so the bound is infinite: JSON has no Infinity, and the report writes null
    (it raised an internal error)."""
    spec = tmp_path / "inf.hhv"
    spec.write_text(textwrap.dedent("""\
        automaton P {
          state x;
          input disturbance w in box(-1e-8, 1e-8);
          mode m { flow { der(x) = -x + w; } }
          initial m { x in point(0); }
        }
        automaton Q { mode n { } initial n { } }
        system S = P || Q;
        property b on S: bounded P.m P.x < 1.01e-8;
        """))
    out = run("check", "--format", "json", "--allow-unknown", spec)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)["results"][0]
    assert result["verdict"] == "unknown"
    assert result["certificate"]["constraints"][0]["bound"] is None


JOBS_SPEC = """\
automaton Heater {
  state x;
  input disturbance d in box(-0.05, 0.05);
  mode on  { flow { der(x) = -x + 2 + d; } inv { x <= 1.5; } }
  mode off { flow { der(x) = -x + d; } inv { x >= 0.5; } }
  initial on { x in box(0.6, 0.7); }
  edge on -> off when x >= 1.5;
  edge off -> on when x <= 0.5;
}
automaton Clock {
  state t;
  mode run { flow { der(t) = 1; } }
  initial run { t in point(0); }
}
system Room = Heater || Clock;
property warm on Room: always Heater.x < 1.6 with { horizon = 10 [s]; step = 0.01 [s]; };
property cold on Room: always Heater.x > 0.4 with { horizon = 10 [s]; step = 0.01 [s]; };
property tight on Room: always Heater.x < 1.45 with { horizon = 10 [s]; };
property cools on Room: ctl EF Heater in off;
property live on Room: deadlock_free;
"""


def test_several_processes_give_the_same_report(tmp_path):
    """-j 2 checks in forked processes (the two properties of one reachability run
    together); the report is the one of -j 1, in the same order, invalid files too."""
    (tmp_path / "a_room.hhv").write_text(JOBS_SPEC)
    (tmp_path / "b_broken.hhv").write_text("automaton {\n")
    (tmp_path / "c_room.hhv").write_text(JOBS_SPEC.replace("1.45", "1.55"))
    reports = []
    for jobs in ("1", "2"):
        out = run("check", "-j", jobs, "--format", "json", tmp_path)
        assert out.returncode == 2, out.stderr          # the broken file
        report = json.loads(out.stdout)
        for result in report["results"]:
            result.pop("time_s")
        reports.append(report)
    assert reports[0] == reports[1]
    verdicts = [(r["file"].rsplit("/", 1)[-1], r["property"], r["verdict"])
                for r in reports[0]["results"]]
    assert verdicts[:5] == [("a_room.hhv", "warm", "proved"), ("a_room.hhv", "cold", "proved"),
                            ("a_room.hhv", "tight", "violated"),
                            ("a_room.hhv", "cools", "proved"), ("a_room.hhv", "live", "unknown")]
    assert verdicts[5] == ("b_broken.hhv", None, "error")
    assert verdicts[8] == ("c_room.hhv", "tight", "proved")


@pytest.mark.parametrize("jobs", ["0", "two"])
def test_jobs_must_be_a_positive_number(jobs, tmp_path):
    out = run("check", "-j", jobs, tmp_path)
    assert out.returncode == 2 and "--jobs" in out.stderr and "at least 1" in out.stderr
    assert "Traceback" not in out.stderr


def test_an_exception_in_a_worker_reaches_the_caller_as_in_one_process(tmp_path, monkeypatch):
    """Under -j the analyses run in forked workers: an invalid spec met inside one
    (SpecError, with its diagnostics) and an exception that cannot be pickled both reach
    check_paths' caller, as they do in one process, instead of breaking the pool."""
    from hhv.check import runner
    from hhv.errors import SpecError
    from hhv.model.property import PropertyKind

    (tmp_path / "room.hhv").write_text(JOBS_SPEC)
    broken = tmp_path / "sub" / "broken.hhv"
    broken.parent.mkdir()
    broken.write_text("automaton {\n")

    class TwoArguments(Exception):
        def __init__(self, a, b):
            super().__init__(f"{a}/{b}")

    def invalid(_model, _prop):
        from hhv.lang.loader import load
        load(broken)

    def unpicklable(_model, _prop):
        raise TwoArguments(1, 2)

    monkeypatch.setitem(runner.ANALYSES, PropertyKind.CTL, invalid)
    with pytest.raises(SpecError) as caught:
        runner.check_paths([str(tmp_path / "room.hhv")], jobs=2)
    assert caught.value.diagnostics and "broken.hhv" in str(caught.value)
    monkeypatch.setitem(runner.ANALYSES, PropertyKind.CTL, unpicklable)
    with pytest.raises(runner.WorkerError, match="TwoArguments: 1/2"):
        runner.check_paths([str(tmp_path / "room.hhv")], jobs=2)


def test_the_default_jobs_follow_a_containers_cpu_quota(tmp_path, monkeypatch):
    """A container started with --cpus 2 sees all the host's processors; its cgroup's
    quota (v2 cpu.max, or v1 cfs_quota_us / cfs_period_us) caps the default -j."""
    from hhv.check import runner

    v2 = tmp_path / "v2"
    v2.mkdir()
    (v2 / "cpu.max").write_text("200000 100000\n")
    assert runner.cgroup_cpu_quota(v2) == 2.0
    (v2 / "cpu.max").write_text("max 100000\n")
    assert runner.cgroup_cpu_quota(v2) is None
    v1 = tmp_path / "v1" / "cpu"
    v1.mkdir(parents=True)
    (v1 / "cpu.cfs_period_us").write_text("100000\n")
    (v1 / "cpu.cfs_quota_us").write_text("150000\n")
    assert runner.cgroup_cpu_quota(v1.parent) == 1.5
    (v1 / "cpu.cfs_quota_us").write_text("-1\n")
    assert runner.cgroup_cpu_quota(v1.parent) is None
    assert runner.cgroup_cpu_quota(tmp_path / "none") is None
    monkeypatch.setattr(runner, "cgroup_cpu_quota", lambda: 1.5)
    assert runner.usable_cpus() == 1
    monkeypatch.setattr(runner, "cgroup_cpu_quota", lambda: None)
    assert runner.usable_cpus() >= 1


def test_help_and_show_do_not_load_the_checker(specs_dir):
    """`hhv --help` answers without the analyses: each command imports what it needs
    (the checker pulls in scipy's optimisers and integrators, about 2 s here)."""
    probe = ("import sys\n"
             "from hhv.cli import main\n"
             "try:\n"
             "    main(['--help'])\n"
             "except SystemExit:\n"
             "    pass\n"
             "assert main(['show', sys.argv[1]]) == 0\n"
             "loaded = [m for m in ('hhv.check.runner', 'scipy.optimize', 'scipy.integrate')\n"
             "          if m in sys.modules]\n"
             "print('loaded:', loaded, file=sys.stderr)\n")
    spec = specs_dir / "regulation.hhv"
    done = subprocess.run([sys.executable, "-c", probe, spec], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "loaded: []" in done.stderr
    from hhv.check import check_paths, collect_spec_files   # the package's names still work
    assert callable(check_paths) and callable(collect_spec_files)


EXTREME = """\
automaton A {
  state x (p [m], v [m/s]);
  input disturbance w [m/s^2] in box(-1e160, 1e160);
  mode m { flow { der(x) = [0, 1; -1, -1] * x + [0; 1] * w; } }
  mode m2 { flow { der(x) = [0, 1; -1, -1] * 1e-300 * x + [0; 1] * w; } }
  initial m { x in point([0; 0]); }
}
automaton B { mode n { } initial n { } }
system S = A || B;
property a on S: always A.x.p <= 5 [m] with { horizon = 2 [s]; step = 0.1 [s]; falsify = 1; };
property d on S: bounded A.m A.x.p <= 5 [m];
property h on S: hinf A.m2 from w to A.x.p below 5;
property s on S: stable_switching A {m, m2};
"""


def test_arithmetic_out_of_the_range_of_doubles_is_unknown_without_warnings(tmp_path):
    """A disturbance bound of 1e160 (its square overflows) and a flow scaled by 1e-300 made
    linprog, cvxpy and the Hamiltonian test raise (exit 4, after numpy's warnings, with
    library source lines, on stderr): each property is `unknown` and says why."""
    spec = tmp_path / "extreme.hhv"
    spec.write_text(EXTREME)
    done = run("check", "-j", "1", "--format", "json", spec)
    assert done.returncode == 3, done.stderr
    assert "Warning" not in done.stderr and "Traceback" not in done.stderr
    results = {r["property"]: r for r in json.loads(done.stdout)["results"]}
    assert set(results) == {"a", "d", "h", "s"}
    assert all(r["verdict"] == "unknown" for r in results.values())
    assert "arithmetic failed" in results["d"]["message"]


def test_an_error_that_is_not_arithmetic_still_exits_4(tmp_path, monkeypatch):
    from hhv.check import runner
    from hhv.model.property import PropertyKind

    spec = tmp_path / "room.hhv"
    spec.write_text(JOBS_SPEC)

    def broken(_model, _prop):
        raise ValueError("a bug of hhv, not of numpy")

    monkeypatch.setitem(runner.ANALYSES, PropertyKind.CTL, broken)
    with pytest.raises(ValueError, match="a bug of hhv"):
        runner.check_paths([str(spec)], jobs=1)


def test_ctrl_c_ends_with_130_and_no_traceback(monkeypatch, capsys):
    from hhv import cli
    from hhv.check import runner

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "check_paths", interrupted)
    assert cli.main(["check", "specs"]) == 130
    assert capsys.readouterr().err == "hhv: interrupted\n"


def test_a_division_by_zero_in_hhvs_own_code_still_exits_4(tmp_path, monkeypatch):
    """Only numpy, scipy and cvxpy's ZeroDivisionError and ValueError count as arithmetic
    that failed; raised by hhv itself, they are bugs, and `--allow-unknown` must not let a
    CI job pass over them as unknowns."""
    from hhv.check import runner
    from hhv.model.property import PropertyKind

    spec = tmp_path / "room.hhv"
    spec.write_text(JOBS_SPEC)

    def broken(_model, _prop):
        return 1 / 0

    monkeypatch.setitem(runner.ANALYSES, PropertyKind.CTL, broken)
    with pytest.raises(ZeroDivisionError):
        runner.check_paths([str(spec)], jobs=1)
