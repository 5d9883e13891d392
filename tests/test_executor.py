"""oceanlab.executor: same results in-process, on local processes and on Dask; resume; a lost
worker is retried, a unit's own exception is not."""

import argparse
import os
import re
import time
import traceback
import uuid
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest

from oceanlab.cli.executor_options import add_executor_args, executor_from_args
from oceanlab.executor import ProgressBar, Unit, UnitError, UnitValueError, dask_cluster, run_units


def seeded_work(seed: int, size: int = 64, calls_dir: str | None = None):
    """Toy unit: seeded numpy work returning every kind of plain value."""
    if calls_dir is not None:
        Path(calls_dir, f"{seed}-{uuid.uuid4().hex}").touch()
    values = np.random.default_rng(seed).normal(size=size)
    return {
        "mean": float(values.mean()),
        "sorted": np.sort(values),
        "counts": np.bincount((values > 0).astype(np.int64), minlength=2),
        "first": np.float32(values[0]),
        "extra": (seed, [None, "text", True]),
    }


def kill_worker_once(marker: str, seed: int):
    """Toy unit that ends its process on the first try (and leaves a marker for the next)."""
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return seeded_work(seed)


def kill_worker_once_others_stored(marker: str, store: str, others: int, seed: int):
    """Toy unit that, on its first try, waits until ``others`` results are stored, then dies."""
    if not os.path.exists(marker):
        deadline = time.monotonic() + 20
        while len(list(Path(store).glob("*.npz"))) < others and time.monotonic() < deadline:
            time.sleep(0.02)
    return kill_worker_once(marker, seed)


def kill_worker_always():
    os._exit(1)


def return_a_set():
    return {1, 2}


def raise_error(calls_dir: str, error: Exception):
    """Toy unit that leaves a file in ``calls_dir`` per call, then raises ``error``."""
    Path(calls_dir, uuid.uuid4().hex).touch()
    raise error


def toy_units(seeds, calls_dir=None):
    return [
        Unit(f"seed-{seed}", seeded_work, {"seed": seed, "calls_dir": calls_dir}) for seed in seeds
    ]


def calls(calls_dir) -> list[str]:
    return sorted(path.name.split("-")[0] for path in Path(calls_dir).iterdir())


def assert_same_results(left: dict, right: dict):
    assert list(left) == list(right)
    for key in left:
        a, b = left[key], right[key]
        assert a["mean"] == b["mean"]
        np.testing.assert_array_equal(a["sorted"], b["sorted"])
        assert a["sorted"].dtype == b["sorted"].dtype
        np.testing.assert_array_equal(a["counts"], b["counts"])
        assert type(a["first"]) is type(b["first"]) is np.float32 and a["first"] == b["first"]
        assert a["extra"] == b["extra"] and isinstance(b["extra"], tuple)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import dask

    # No dask-level tolerance for dying workers, so run_units' own resubmission is exercised.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as local_cluster:
            yield local_cluster


@pytest.fixture(scope="module")
def client(cluster):
    from distributed import Client

    with Client(cluster, set_as_default=False) as dask_client:
        yield dask_client


def test_same_results_in_process_local_pool_and_dask(cluster, client):
    units = toy_units(range(5))
    in_process = run_units(units)
    assert list(in_process) == [unit.key for unit in units]
    assert in_process["seed-0"]["mean"] != in_process["seed-1"]["mean"]
    assert_same_results(in_process, run_units(units, workers=2))
    assert_same_results(in_process, run_units(units, executor="dask", scheduler=client))
    for scheduler in (cluster.scheduler_address, cluster):  # an address, a cluster object
        some = run_units(units[:2], executor="dask", scheduler=scheduler)
        assert_same_results({key: in_process[key] for key in some}, some)


# Early on purpose: the cluster restarts the killed workers while the local tests run.
def test_dask_unit_that_always_kills_its_worker_fails_with_its_key(client):
    units = [Unit("always-dies", kill_worker_always)]
    with pytest.raises(UnitError, match="'always-dies' killed its dask worker on 2 submissions"):
        run_units(units, executor="dask", scheduler=client, retries=1)


def test_store_resumes_only_unfinished_units(tmp_path):
    calls_dir = tmp_path / "calls"
    calls_dir.mkdir()
    units = toy_units(range(4), str(calls_dir))
    first = run_units(units[:2], store=tmp_path / "store")
    assert calls(calls_dir) == ["0", "1"]
    assert sorted(p.name for p in (tmp_path / "store").iterdir()) == ["seed-0.npz", "seed-1.npz"]

    seen = []
    resumed = run_units(units, store=tmp_path / "store", progress=lambda *a: seen.append(a))
    assert calls(calls_dir) == ["0", "1", "2", "3"]  # only the two unfinished units ran
    assert [done for done, _, _ in seen] == [1, 2, 3, 4] and {t for _, t, _ in seen} == {4}
    assert sorted(key for _, _, key in seen) == [unit.key for unit in units]
    assert_same_results(first, {key: resumed[key] for key in first})
    assert_same_results(run_units(toy_units(range(4))), resumed)
    with np.load(tmp_path / "store" / "seed-3.npz", allow_pickle=False) as saved:
        assert "meta" in saved.files  # plain npz: loads without pickle


def test_store_refuses_results_of_other_work(tmp_path):
    run_units(toy_units([7]), store=tmp_path)
    changed = [Unit("seed-7", seeded_work, {"seed": 8})]
    with pytest.raises(ValueError, match="seed-7.*other arguments"):
        run_units(changed, store=tmp_path)


def test_store_keys_are_escaped_and_results_must_be_plain(tmp_path):
    odd_key = [Unit("video 3/run 1", seeded_work, {"seed": 3})]
    assert run_units(odd_key, store=tmp_path)["video 3/run 1"]["extra"][0] == 3
    assert (tmp_path / "video%203%2Frun%201.npz").exists()
    assert run_units(odd_key, store=tmp_path)["video 3/run 1"]["extra"][0] == 3
    with pytest.raises(TypeError, match="set-unit.*plain"):
        run_units([Unit("set-unit", return_a_set)])


def test_local_worker_death_is_retried_and_other_results_kept(tmp_path):
    marker, store, calls_dir = tmp_path / "killed-once", tmp_path / "store", tmp_path / "calls"
    calls_dir.mkdir()
    killer = {"marker": str(marker), "store": str(store), "others": 3, "seed": 11}
    units = [Unit("killer", kill_worker_once_others_stored, killer)]
    units += toy_units(range(3), str(calls_dir))
    results = run_units(units, workers=2, store=store)
    assert marker.exists()
    assert calls(calls_dir) == ["0", "1", "2"]  # finished before the crash: kept, not rerun
    expected = run_units([Unit("killer", seeded_work, {"seed": 11})] + toy_units(range(3)))
    assert_same_results(expected, results)
    assert len(list(store.glob("*.npz"))) == 4


def test_local_unit_that_always_kills_its_worker_fails_with_its_key():
    units = [Unit("always-dies", kill_worker_always)] + toy_units([2])
    with pytest.raises(UnitError, match="'always-dies' killed its worker process 2 times"):
        run_units(units, workers=2, retries=1)


def test_dask_worker_death_is_resubmitted(client, tmp_path):
    marker = tmp_path / "killed-once"
    units = [Unit("killer", kill_worker_once, {"marker": str(marker), "seed": 11})]
    units += toy_units(range(2))
    results = run_units(units, executor="dask", scheduler=client, retries=2)
    assert marker.exists()
    expected = run_units([Unit("killer", seeded_work, {"seed": 11})] + toy_units(range(2)))
    assert_same_results(expected, results)


def run_options(where: str, request) -> dict:
    """run_units options for in-process, a 2-worker local pool or the session's LocalCluster."""
    if where == "dask":
        return {"executor": "dask", "scheduler": request.getfixturevalue("local_cluster")}
    return {"in-process": {}, "local": {"workers": 2}}[where]


@pytest.mark.parametrize("where", ["in-process", "local", "dask"])
def test_unit_exception_fails_the_run_at_once_with_its_key(where, tmp_path, request):
    bad = {"calls_dir": str(tmp_path), "error": ValueError("bad input")}
    units = toy_units([1]) + [Unit("bad-unit", raise_error, bad)]
    with pytest.raises(UnitValueError, match=r"^unit 'bad-unit' failed: ValueError: bad input$") \
            as failure:
        run_units(units, retries=2, **run_options(where, request))
    assert len(list(tmp_path.iterdir())) == 1  # called once: no retry despite retries=2
    assert failure.value.key == "bad-unit"
    assert isinstance(failure.value.__cause__, ValueError)
    shown = "".join(traceback.format_exception(failure.value))
    assert ", in raise_error\n" in shown  # the traceback shows where the unit raised


@pytest.mark.parametrize("where", ["local", "dask"])
def test_unit_raising_a_lost_worker_error_itself_is_not_retried(where, tmp_path, request):
    from distributed.comm import CommClosedError

    error = {"local": BrokenProcessPool, "dask": CommClosedError}[where]("raised by the unit")
    units = [Unit("bad-unit", raise_error, {"calls_dir": str(tmp_path), "error": error})]
    with pytest.raises(UnitError, match=rf"'bad-unit' failed: {type(error).__name__}: raised by"):
        run_units(units, **run_options(where, request))
    assert len(list(tmp_path.iterdir())) == 1


def test_dask_worker_death_on_local_cluster_is_retried_and_the_run_completes(local_cluster,
                                                                             tmp_path):
    marker = tmp_path / "killed-once"
    units = [Unit("killer", kill_worker_once, {"marker": str(marker), "seed": 5})]
    units += toy_units([6])
    results = run_units(units, executor="dask", scheduler=local_cluster)
    assert marker.exists()
    expected = run_units([Unit("killer", seeded_work, {"seed": 5})] + toy_units([6]))
    assert_same_results(expected, results)


def test_progress_bar_draws_on_stderr(capsys):
    bar = ProgressBar("toy units")
    run_units(toy_units(range(3)), progress=bar)
    err = capsys.readouterr().err
    assert "toy units" in err and "3/3" in err and bar.bar is None


def test_progress_bar_rate_counts_the_wait_for_the_first_result(capsys):
    bar = ProgressBar("toy units")
    time.sleep(0.3)  # the first unit's work
    bar(1, 2, "first")
    rate = float(re.search(r"([\d.]+)unit/s", capsys.readouterr().err).group(1))
    assert rate < 5  # 1 unit in >= 0.3 s, not 1 unit in the microseconds since the bar appeared
    bar.close()


def test_unit_rejects_lambdas_and_duplicate_keys():
    with pytest.raises(ValueError, match="module-level"):
        Unit("lambda", lambda: 1)
    with pytest.raises(ValueError, match="unique"):
        run_units(toy_units([1, 1]))


def parse(argv):
    parser = argparse.ArgumentParser()
    add_executor_args(parser)
    return executor_from_args(parser.parse_args(argv))


def test_executor_args(cluster, monkeypatch):
    assert parse([]) == {"executor": "local", "workers": 1}
    assert parse(["--workers", "3"]) == {"executor": "local", "workers": 3}
    with pytest.raises(ValueError, match="--workers"):
        parse(["--workers", "0"])
    with pytest.raises(ValueError, match="--scheduler"):
        parse(["--executor", "dask"])
    with pytest.raises(ValueError, match="--executor dask"):
        parse(["--scheduler", cluster.scheduler_address])
    options = parse(["--executor", "dask", "--scheduler", cluster.scheduler_address])
    assert options["scheduler"] == cluster.scheduler_address
    with pytest.raises(ValueError, match="not a dask scheduler"):
        parse(["--executor", "dask", "--scheduler", "no-port"])
    monkeypatch.setattr(dask_cluster, "SCHEDULER_TIMEOUT_S", 1.0)
    start = time.monotonic()
    with pytest.raises(ValueError, match="cannot reach"):
        parse(["--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"])
    assert time.monotonic() - start < 10


def sleep_and_say(pid_file: str):
    """Toy unit: write this worker's pid, then work far longer than any test waits."""
    Path(pid_file).write_text(str(os.getpid()))
    time.sleep(600)


def test_local_workers_end_when_the_process_running_the_pool_is_killed(tmp_path):
    import signal
    import subprocess
    import sys

    pid_file = tmp_path / "worker.pid"
    script = ("import sys; sys.path.insert(0, sys.argv[1])\n"
              "from test_executor import sleep_and_say\n"
              "from oceanlab.executor import Unit, run_units\n"
              "if __name__ == '__main__':\n"
              "    run_units([Unit('a', sleep_and_say, {'pid_file': sys.argv[2]}),\n"
              "               Unit('b', sleep_and_say, {'pid_file': sys.argv[2] + '2'})],\n"
              "              workers=2)\n")
    main = tmp_path / "pool.py"
    main.write_text(script)
    parent = subprocess.Popen([sys.executable, str(main), str(Path(__file__).parent),
                               str(pid_file)])
    pid_files = [pid_file, Path(f"{pid_file}2")]
    deadline = time.monotonic() + 60
    while not all(f.is_file() for f in pid_files) and time.monotonic() < deadline:
        time.sleep(0.1)
    workers = [int(f.read_text()) for f in pid_files]
    parent.send_signal(signal.SIGKILL)  # no chance to stop its workers itself
    parent.wait()

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True
    deadline = time.monotonic() + 30
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [w for w in workers if alive(w)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, "workers outlived the process running their pool by 30 s"
