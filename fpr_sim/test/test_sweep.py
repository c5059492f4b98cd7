"""fpr-sweep: case expansion, hashing, the objective and the journal without Ray; then real runs on an embedded Ray and
a two-node cluster."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import types
from pathlib import Path

import numba
import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters, load_parameter_overlay
from fpr_control.maths.trajectory import Mission, MissionError, check_mission
from fpr_sim.loop import report
from fpr_sim.batch import sweep, sweep_table
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.batch.sweep_runner import main as sweep_main
from fpr_sim.batch.sweep_runner import connect, run_cases
from warm_check import assert_workers_were_warm

REFUSED_MISSION = ("mission:\n  start: [0, 0, 0, 0, 0, 0, -0.8, -0.8, -0.8]\n"
                   "  segments:\n    - {to: {q1: 0.2, q2: 0.2, q3: 0.2}, duration: 2}\n")
# 2 missions x 3 controllers x 2 seeds = 12 cases; 4 run (0.5 s each), 8 are refused (a bad gain, a bad mission)
SMALL_SWEEP = """sweep:
  missions: [mission_short.yaml, refused_mission.yaml]
  seeds: [0, 1]
  duration: 0.5
  controller:
    - product: {control.kp: [4, 6]}
    - label: bad gain
      set: {control.kp: -1.0}
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture
def small_sweep(tmp_path):
    write(tmp_path, "refused_mission.yaml", REFUSED_MISSION)
    return write(tmp_path, "small.yaml", SMALL_SWEEP)


# --- without Ray ----------------------------------------------------------------------------------------------------
def test_grids_expand_to_products_zips_and_unions(tmp_path):
    path = write(tmp_path, "grid.yaml", """sweep:
  missions: [mission_short.yaml]
  seeds: {range: [3, 5]}
  plant:
    product:
      drone.mass: [1.5, 1.65]
    zip:
      drone.joint_offset: [[0, 0, 0.01], [0, 0, 0.05]]
      disturbance.drag: [[1, 1, 1], [2, 2, 2]]
  controller:
    - label: default
    - label: gains
      product: {control.kp: {linspace: [2, 6, 3]}}
      set: {control.kd: 5}
""")
    cases = sweep.load_sweep(path)
    assert len(cases) == 1 * (1 + 3) * (2 * 2) * 2
    assert [c["index"] for c in cases] == list(range(len(cases)))
    assert {c["seed"] for c in cases} == {3, 4}
    plants = {json.dumps(c["plant"], sort_keys=True) for c in cases}
    assert plants == {json.dumps({"drone.mass": m, "drone.joint_offset": [0.0, 0.0, z], "disturbance.drag": [d] * 3},
                                 sort_keys=True) for m in (1.5, 1.65) for z, d in ((0.01, 1.0), (0.05, 2.0))}
    controllers = {(c["controller_label"], json.dumps(c["controller"], sort_keys=True)) for c in cases}
    assert controllers == {("default", "{}")} | {
        ("gains", json.dumps({"control.kd": 5.0, "control.kp": kp}, sort_keys=True)) for kp in (2.0, 4.0, 6.0)
    }
    # every case carries its own parameters and mission: nothing points back at a file
    assert cases[0]["params"] == RobotParameters.from_yaml(config_path("params.yaml")).to_flat()
    assert (
        Mission.from_dict(cases[0]["mission_spec"]).duration
        == Mission.from_yaml(config_path("mission_short.yaml")).duration
    )


def test_a_case_hash_depends_on_the_case_not_on_its_place_or_number_spelling(tmp_path):
    one = write(tmp_path, "one.yaml", "sweep:\n  missions: [mission_short.yaml]\n  seeds: [0, 1]\n"
                                      "  controller: {product: {control.kp: [4, 6]}}\n")
    other = write(tmp_path, "other.yaml", "sweep:\n  missions: [mission_short.yaml]\n  seeds: [1]\n"
                                          "  controller: {product: {control.kp: [6.0]}}\n")
    first, second = sweep.load_sweep(one), sweep.load_sweep(other)
    by_key = {(c["seed"], c["controller"]["control.kp"]): c["hash"] for c in first}
    assert len(set(by_key.values())) == 4
    assert second[0]["index"] == 0 and first[3]["index"] == 3       # another place in another sweep ...
    assert second[0]["hash"] == by_key[(1, 6.0)] == first[3]["hash"]  # ... the same case (6 and 6.0 alike)
    assert sweep.case_hash({**first[0], "seed": 7}) != first[0]["hash"]


def test_a_set_may_name_a_partial_parameter_file_as_the_shipped_example_does_for_the_papers_controller():
    cases = sweep.load_sweep(config_path("sweep_example.yaml", "fpr_sim"))
    paper = {c["controller_label"]: c["controller"] for c in cases}["paper"]
    assert paper == load_parameter_overlay(config_path("paper_controller.yaml"))
    assert RobotParameters.from_flat({**cases[0]["params"], **paper}) == RobotParameters.from_yaml(
        config_path("params.yaml"), config_path("paper_controller.yaml"))
    assert len(cases) == 12


@pytest.mark.parametrize("body, words", [
    ("  colour: red\n", "unknown key(s) colour"),
    ("  plant: {product: {control.kp: [4]}}\n", "control.kp cannot be swept here"),
    ("  controller: {product: {control.kq: [4]}}\n", "control.kq cannot be swept here"),
    ("  controller: {zip: {control.kp: [4, 5], control.kd: [4]}}\n", "zip lists differ in length"),
    ("  controller: {product: {control.kp: [4, 4.0]}}\n", "are the same case"),
    ("  missions: [no_such_mission.yaml]\n", "no_such_mission.yaml is neither a file"),
    ("  seeds: [-1]\n", "seeds are non-negative integers"),
    ("  plant: {set: paper_controller.yaml}\n", "control.attitude_observer_gain, control.drag_model"),
    ("  controller: {set: no_such_file.yaml}\n", "no_such_file.yaml is neither a file"),
    ("  duration: 0\n", "must be a positive number"),
])
def test_a_malformed_sweep_file_gets_one_line_and_exit_2(tmp_path, capsys, body, words):
    path = write(tmp_path, "bad.yaml", "sweep:\n" + ("" if "missions" in body else "  missions: [mission_short.yaml]\n")
                 + body)
    with pytest.raises(sweep.SweepError, match=words.replace("(", r"\(").replace(")", r"\)")):
        sweep.load_sweep(path)
    assert sweep_main([str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_dry_run_lists_every_case_and_the_count(small_sweep, capsys, tmp_path):
    assert sweep_main([str(small_sweep), "--dry-run", "--out", str(tmp_path / "never")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"12 cases, 0 of them already in {tmp_path / 'never'}"
    assert len(out) == 13 and sum("refused_mission.yaml" in line for line in out) == 6
    assert not (tmp_path / "never").exists()


def test_objective_is_the_worst_error_relative_to_the_papers_bounds():
    names = report.COORDINATE_NAMES
    half = {n: (report.PASSIVE_BOUND if i < 9 else report.ATTITUDE_BOUND) / 2 for i, n in enumerate(names)}
    assert sweep.objective(half, saturated=False) == pytest.approx(0.5)
    assert sweep.objective({**half, "theta2": 3 * report.ATTITUDE_BOUND}, saturated=False) == pytest.approx(3.0)
    assert sweep.objective({**half, "q1": 2 * report.PASSIVE_BOUND}, saturated=False) == pytest.approx(2.0)
    assert sweep.objective(half, saturated=True) == math.inf
    assert sweep.objective({**half, "x": math.nan}, saturated=False) == math.inf
    assert sweep.worst_case([{"objective": 0.2}, {"objective": 0.7}]) == 0.7
    assert sweep.worst_case([{"objective": 0.2}, {"status": "refused", "objective": math.inf}]) == math.inf
    assert sweep.worst_case([]) == math.inf


def test_a_finished_run_beyond_the_joint_limit_counts_as_diverged():
    params = RobotParameters()
    record = report.RunRecord.allocate(4)
    record.time[:] = np.arange(4) * 0.001
    record.coordinates[:, 6:9] = -0.8
    record.reference[:, 6:9] = -0.8
    assert sweep.divergence(record, params) is None
    record.coordinates[3, 2] = sweep.LOST_TRACK + 0.01   # z 1.01 m off its reference: the mission is lost
    assert sweep.divergence(record, params).startswith("at t = 0.003 s: z 1.010 m or rad off its reference")
    record.coordinates[2, 7] = -(params.joint_limit + 0.01)   # earlier: the first step's reason is given
    assert sweep.divergence(record, params).startswith("at t = 0.002 s: leg 2 at |q| = 1.5808 rad beyond the joint "
                                                       "limit")
    record.coordinates[1, 0] = math.nan
    assert sweep.divergence(record, params) == "at t = 0.001 s: non-finite state"


def test_run_case_is_the_bare_closed_loop_and_refuses_in_a_row(small_sweep):
    cases = sweep.load_sweep(small_sweep)
    case = next(c for c in cases if c["controller"] == {"control.kp": 6.0} and c["mission"] == "mission_short.yaml")
    params = RobotParameters.from_yaml(config_path("params.yaml")).replace(kp=6.0)
    record, _ = ClosedLoop(params, Mission.from_yaml(config_path("mission_short.yaml")), seed=case["seed"]).run(0.5)
    row = sweep.run_case(case)
    expected = report.summarise(record, case["seed"], 1.0)
    assert row["status"] == "finished" and row["reason"] == ""
    assert [row[f"mean.{n}"] for n in report.COORDINATE_NAMES] == list(expected["mean_abs_error"].values())
    assert row["objective"] == sweep.objective(expected["mean_abs_error"], row["saturated"])
    assert row["peak_thrust"] == record.thrust.max() and row["controller.control.kp"] == 6.0
    assert row["kernels_compiled"] == 0   # the loop above loaded every kernel a case needs

    bad_gain = sweep.run_case(next(c for c in cases if c["controller_label"] == "bad gain"))
    assert bad_gain["status"] == "refused" and "control.kp" in bad_gain["reason"]
    assert bad_gain["objective"] == math.inf and "mean.x" not in bad_gain
    bad_mission = sweep.run_case(next(c for c in cases if c["mission"] == "refused_mission.yaml"
                                      and c["controller_label"] is None))
    with pytest.raises(MissionError) as refused:
        check_mission(Mission.from_yaml(small_sweep.parent / "refused_mission.yaml"), params)
    assert bad_mission["status"] == "refused" and bad_mission["reason"] == str(refused.value)


def test_the_compile_counter_sees_a_compilation():
    module = types.ModuleType("probe_package.kernels")
    module.twice = numba.njit(cache=False)(lambda x: 2 * x)
    sys.modules[module.__name__] = module
    try:
        assert sweep.compiled_kernel_count(("probe_package",)) == 0
        module.twice(1.5)
        assert sweep.compiled_kernel_count(("probe_package",)) == 1
        module.twice(2.5)   # the same signature: no new compilation
        assert sweep.compiled_kernel_count(("probe_package",)) == 1
    finally:
        del sys.modules[module.__name__]


def test_the_journal_keeps_whole_rows_through_a_torn_line_and_tables_match(tmp_path):
    store = sweep_table.ResultStore(tmp_path)
    rows = [{"case_hash": "a", "case_index": 1, "status": "finished", "objective": 0.25, "mean.x": 1e-3},
            {"case_hash": "b", "case_index": 0, "status": "refused", "objective": math.inf, "reason": "bad"}]
    for row in rows:
        store.append(row)
    with open(tmp_path / sweep_table.JOURNAL, "a") as handle:
        handle.write('{"case_hash": "c", "stat')      # a driver killed mid-write
    reopened = sweep_table.ResultStore(tmp_path)
    assert reopened.rows == rows and reopened.torn == 1 and reopened.done() == {"a", "b"}
    reopened.append({**rows[0], "objective": 0.5})   # a re-run of the same case: the latest row wins
    assert [json.loads(line)["case_hash"] for line in (tmp_path / sweep_table.JOURNAL).read_text().splitlines()] \
        == ["a", "b", "a"]
    assert reopened.done(redo=("refused",)) == {"a"}
    parquet, csv = reopened.write_tables()
    table = sweep_table.read_table(parquet)
    assert [r["case_hash"] for r in table] == ["b", "a"]          # in case order
    assert table[1]["objective"] == 0.5 and table[0]["objective"] == math.inf and table[1]["reason"] is None
    assert csv.read_text().splitlines()[0].split(",")[:3] == ['"case_hash"', '"case_index"', '"status"']


def test_a_reload_trusts_the_journal_over_rows_an_interrupt_left_behind(tmp_path):
    store = sweep_table.ResultStore(tmp_path)
    store.append({"case_hash": "a", "case_index": 0, "status": "finished"})
    with open(tmp_path / sweep_table.JOURNAL, "a") as handle:   # Ctrl-C after the write, before `rows` had it
        handle.write(json.dumps({"case_hash": "b", "case_index": 1, "status": "finished"}) + "\n")
        handle.write('{"case_hash": "c", "sta')                   # and a line cut short
    assert [row["case_hash"] for row in store.latest()] == ["a"]
    store.reload()
    assert [row["case_hash"] for row in store.latest()] == ["a", "b"] and store.torn == 1
    assert [row["case_hash"] for row in sweep_table.read_table(store.write_tables()[0])] == ["a", "b"]


# --- on Ray ---------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def embedded_ray():
    """One embedded Ray (2 CPUs) for the module's in-process runs; fpr-sweep reuses it and leaves it running."""
    import ray

    started, slots = connect(None, 2)
    assert started and slots == 2
    yield
    ray.shutdown()


def rows_by_hash(folder: Path) -> dict:
    return {row["case_hash"]: row for row in sweep_table.read_table(folder / "results.parquet")}


@pytest.fixture(scope="module")
def embedded_results(embedded_ray, tmp_path_factory):
    folder = tmp_path_factory.mktemp("embedded")
    write(folder, "refused_mission.yaml", REFUSED_MISSION)
    path = write(folder, "small.yaml", SMALL_SWEEP)
    assert sweep_main([str(path), "--out", str(folder / "out")]) == 0
    return path, folder / "out"


def test_an_embedded_sweep_writes_a_row_per_case_with_failures_as_rows(embedded_results):
    path, out = embedded_results
    rows = rows_by_hash(out)
    cases = sweep.load_sweep(path)
    assert set(rows) == {c["hash"] for c in cases}
    statuses = {h: r["status"] for h, r in rows.items()}
    assert sorted(statuses.values()) == ["finished"] * 4 + ["refused"] * 8
    for case in cases:
        row = rows[case["hash"]]
        assert (row["status"] == "finished") == (case["mission"] == "mission_short.yaml"
                                                 and case["controller_label"] is None)
    assert len({r["worker"] for r in rows.values()}) == 2      # two worker processes shared the cases
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 13
    summary = json.loads((out / "summary.json").read_text())
    assert summary["statuses"] == {"finished": 4, "diverged": 0, "refused": 8, "crashed": 0}
    assert summary["cases_in_sweep"] == 12 and summary["interrupted"] is False
    configurations = {(c["configuration"]["controller.control.kp"], c["configuration"]["controller_label"]): c
                      for c in summary["configurations"]}
    assert set(configurations) == {(4.0, None), (6.0, None), (-1.0, "bad gain")}
    for (kp, _), configuration in configurations.items():   # worst over missions and seeds: the refused mission too
        members = [r for r in rows.values() if r["controller.control.kp"] == kp]
        assert configuration["cases"] == len(members) == 4
        assert configuration["worst_case_objective"] == max(r["objective"] for r in members) == math.inf
    assert summary["best_case"]["objective"] == min(r["objective"] for r in rows.values()) < math.inf
    for name in ("controller.control.kp", "mission", "controller_label"):
        assert (out / f"error_vs_{name}.png").stat().st_size > 10_000
    assert summary["kernels_compiled_in_workers"] == sum(row["kernels_compiled"] for row in rows.values())
    assert_workers_were_warm(rows.values(), summary["driver_code_version"])   # last: it may xfail (see there)


def test_a_worker_that_dies_is_a_crashed_row_and_the_sweep_goes_on(embedded_ray, small_sweep):
    cases = [c for c in sweep.load_sweep(small_sweep) if c["controller_label"] == "bad gain"]   # 4 quick cases

    def dies_on_seed_1(case):
        if case["seed"] == 1 and case["mission"] == "mission_short.yaml":
            os._exit(3)
        return sweep.run_case(case)

    rows = []
    run_cases(cases, rows.append, slots=2, runner=dies_on_seed_1)
    by_hash = {row["case_hash"]: row for row in rows}
    assert len(rows) == 4 and set(by_hash) == {c["hash"] for c in cases}
    crashed = [c for c in cases if c["seed"] == 1 and c["mission"] == "mission_short.yaml"]
    for case in cases:
        row = by_hash[case["hash"]]
        if case in crashed:
            assert row["status"] == "crashed" and "Worker" in row["reason"] and row["objective"] == math.inf
        else:
            assert row["status"] == "refused"


def test_an_interrupted_sweep_resumes_without_running_a_case_twice(embedded_ray, tmp_path):
    path = write(tmp_path, "resume.yaml", "sweep:\n  missions: [mission_short.yaml]\n  seeds: {range: [0, 8]}\n")
    out = tmp_path / "out"
    journal = out / sweep_table.JOURNAL
    driver = subprocess.Popen([sys.executable, "-m", "fpr_sim.batch.sweep_runner", str(path), "--out", str(out),
                               "--workers", "1", "--no-plots"], start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300   # a cold kernel cache (sources just edited) takes a minute
        while not (journal.exists() and journal.read_text().count("\n") >= 2):
            assert driver.poll() is None and time.monotonic() < deadline, driver.stderr.read()
            time.sleep(0.05)
        driver.send_signal(signal.SIGINT)                     # Ctrl-C
        assert driver.wait(timeout=60) == 130
    finally:
        if driver.poll() is None:
            driver.kill()
    assert "interrupted" in driver.stderr.read()
    first = [json.loads(line) for line in journal.read_text().splitlines()]
    assert 2 <= len(first) < 8
    assert len(sweep_table.read_table(out / "results.parquet")) == len(first)
    _assert_no_process_left(driver.pid)

    assert sweep_main([str(path), "--out", str(out), "--no-plots"]) == 0
    rows = [json.loads(line) for line in journal.read_text().splitlines()]
    assert rows[:len(first)] == first                                   # kept as they were
    assert sorted(r["seed"] for r in rows) == list(range(8))            # each case once
    assert json.loads((out / "summary.json").read_text())["run_now"] == 8 - len(first)


def _assert_no_process_left(session: int) -> None:
    """No process of the session `session` (one we started with start_new_session) is alive."""
    left = subprocess.run(["ps", "-o", "pid=,cmd=", "-s", str(session)], capture_output=True, text=True).stdout
    assert left.strip() == "", left


# --- a real two-node cluster on this machine -------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("", 0))
        return probe.getsockname()[1]


def _node_ports() -> list[str]:
    """Every port a node opens, free ones: two nodes on one machine must not collide (nor with other users' Ray)."""
    options = ["--node-manager-port", "--object-manager-port", "--dashboard-agent-listen-port",
               "--dashboard-agent-grpc-port", "--metrics-export-port", "--runtime-env-agent-port"]
    return [item for option in options for item in (option, str(_free_port()))]


def _start_node(arguments: list[str], log: Path) -> subprocess.Popen:
    node = subprocess.Popen(["ray", "start", "--block", "--num-cpus", "1", "--disable-usage-stats", *arguments,
                             *_node_ports()], start_new_session=True, stdout=open(log, "w"), stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 90
    while "Ray runtime started" not in log.read_text():
        assert node.poll() is None and time.monotonic() < deadline, log.read_text()[-2000:]
        time.sleep(0.2)
    return node


@pytest.fixture(scope="module")
def two_node_cluster(tmp_path_factory):
    """`ray start --head` on a free port and a second node joining it, one CPU each; both stopped at the end
    (SIGTERM to the blocking `ray start`, which stops its node; stragglers of their sessions killed by pid).
    Ray takes 127.0.0.1 for "this machine only" and refuses it to a cluster, so the two nodes take two other
    addresses of the loopback range, 127.0.0.2 and 127.0.0.3: the traffic never leaves this machine."""
    logs = tmp_path_factory.mktemp("cluster")
    address = f"127.0.0.2:{_free_port()}"
    nodes = []
    env_key = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
    saved = os.environ.pop(env_key, None)   # the embedded runs' single-node switch must not reach the nodes
    try:
        nodes.append(_start_node(["--head", "--node-ip-address", "127.0.0.2", "--port", address.rsplit(":", 1)[1],
                                  "--include-dashboard", "false", "--temp-dir", f"/tmp/fpr-ray-{os.getpid()}"],
                                 logs / "head.log"))
        nodes.append(_start_node(["--address", address, "--node-ip-address", "127.0.0.3"], logs / "node2.log"))
        yield address
    finally:
        if saved is not None:
            os.environ[env_key] = saved
        for node in reversed(nodes):
            node.send_signal(signal.SIGTERM)
        for node in reversed(nodes):
            try:
                node.wait(timeout=60)
            except subprocess.TimeoutExpired:
                node.kill()
        for node in nodes:
            pids = subprocess.run(["ps", "-o", "pid=", "-s", str(node.pid)], capture_output=True, text=True).stdout
            for pid in map(int, pids.split()):
                os.kill(pid, signal.SIGKILL)
        for node in nodes:
            _assert_no_process_left(node.pid)


@pytest.mark.slow
def test_a_two_node_cluster_gives_the_embedded_results_case_by_case(embedded_results, two_node_cluster):
    path, embedded_out = embedded_results
    out = path.parent / "cluster"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "fpr_sim.batch.sweep_runner",
            str(path),
            "--address",
            two_node_cluster,
            "--out",
            str(out),
            "--no-plots",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    embedded, cluster = rows_by_hash(embedded_out), rows_by_hash(out)
    assert set(cluster) == set(embedded)
    numbers = [f"{kind}.{n}" for kind in ("mean", "max") for n in report.COORDINATE_NAMES] + [
        "objective",
        "peak_thrust",
    ]
    for case_hash, row in cluster.items():
        assert row["status"] == embedded[case_hash]["status"] and row["reason"] == embedded[case_hash]["reason"]
        if row["status"] == "finished":
            for column in numbers:
                assert abs(row[column] - embedded[case_hash][column]) <= 1e-12, (case_hash, column)
    assert len({r["ray_node"] for r in cluster.values() if r["status"] == "finished"}) == 2   # both nodes ran cases
    assert_workers_were_warm(cluster.values(), json.loads((out / "summary.json").read_text())["driver_code_version"])
