"""``massgrade batch --scheduler`` on real ``dask scheduler`` and ``dask worker`` processes: a worker that dies, TLS.

The test starts the cluster's processes on free local ports and tears them
down.  TLS certificates come from ``openssl`` (a CA and one certificate it
signed); ``massgrade`` finds them in Dask's own configuration (environment
variables ``DASK_DISTRIBUTED__COMM__TLS__*``), as a user's cluster would.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from dask.distributed import Client, Security

from analysis.rundir import BATCH_FILE, MANIFEST_FILE, read_manifest

pytestmark = [pytest.mark.sumo, pytest.mark.slow]
DASK = str(Path(sys.executable).with_name("dask"))
EXPERIMENT = """
name = "cluster"
seed = 5
[run]
duration_s = 40.0
rows_per_chunk = 300
[fleet]
n_trucks = 3
[[estimators]]
name = "mffrls"
kind = "mffrls"
"""


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextmanager
def cluster(workers: int, tls: list[str] | None = None) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """A scheduler and ``workers`` one-thread workers (no nanny) on local ports: (its address, the workers)."""
    protocol = "tls" if tls else "tcp"
    address = f"{protocol}://127.0.0.1:{_free_port()}"
    options = tls or []
    processes = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                                   "--protocol", protocol, "--no-dashboard", *options],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for i in range(workers):
            processes.append(subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--no-nanny",
                                               "--no-dashboard", "--name", f"w{i}", *options],
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        yield address, processes[1:]
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()


def _wait_for_workers(address: str, n: int, security: Security | None = None) -> None:
    with Client(address, timeout=60, security=security) as client:
        client.wait_for_workers(n, timeout=120)


def _batch(experiment: Path, out: Path, address: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "runner.cli.main", "batch", str(experiment), "--seeds", "5", "6",
                             "--scheduler", address, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **(env or {})})


def _statuses(out: Path) -> list[str]:
    return [run["status"] for run in json.loads((out / BATCH_FILE).read_text())["runs"]]


@pytest.fixture
def experiment(tmp_path) -> Path:
    path = tmp_path / "cluster.toml"
    path.write_text(EXPERIMENT)
    return path


def test_a_dask_worker_that_dies_mid_run_loses_no_run(experiment, tmp_path):
    out = tmp_path / "batch"
    with cluster(2) as (address, workers):
        _wait_for_workers(address, 2)
        batch = _batch(experiment, out, address)
        deadline = time.monotonic() + 300
        while not any(len(read_manifest(m.parent)["chunks"]) >= 1 for m in out.glob(f"*/{MANIFEST_FILE}")):
            assert time.monotonic() < deadline and batch.poll() is None, "no run wrote a chunk"
            time.sleep(0.1)
        os.kill(workers[0].pid, signal.SIGKILL)  # its run in flight goes to the other worker
        _stdout, stderr = batch.communicate(timeout=900)
        assert workers[0].wait(timeout=10) == -signal.SIGKILL
    assert batch.returncode == 0, stderr
    assert _statuses(out) == ["complete", "complete"]


def _certificates(folder: Path) -> dict[str, Path]:
    """A CA and a certificate for 127.0.0.1 signed by it (openssl), valid for a day."""
    names = {k: folder / f"{k}" for k in ("ca.pem", "ca.key", "node.pem", "node.key", "node.csr", "san.cnf")}
    names["san.cnf"].write_text("subjectAltName=IP:127.0.0.1\n")

    def openssl(*args):
        subprocess.run(["openssl", *args], check=True, capture_output=True)

    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", names["ca.key"], "-out", names["ca.pem"],
            "-days", "1", "-subj", "/CN=massgrade-test-ca")
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", names["node.key"], "-out", names["node.csr"],
            "-subj", "/CN=127.0.0.1")
    openssl("x509", "-req", "-in", names["node.csr"], "-CA", names["ca.pem"], "-CAkey", names["ca.key"],
            "-CAcreateserial", "-out", names["node.pem"], "-days", "1", "-extfile", names["san.cnf"])
    return names


def test_a_tls_cluster_with_certificates_from_dask_config(experiment, tmp_path):
    certs = _certificates(tmp_path)
    tls = ["--tls-ca-file", str(certs["ca.pem"]), "--tls-cert", str(certs["node.pem"]),
           "--tls-key", str(certs["node.key"])]
    config = {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(certs["ca.pem"]),
              "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(certs["node.pem"]),
              "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(certs["node.key"]),
              "DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True"}
    security = Security(tls_ca_file=str(certs["ca.pem"]), tls_client_cert=str(certs["node.pem"]),
                        tls_client_key=str(certs["node.key"]), require_encryption=True)
    out = tmp_path / "batch"
    with cluster(1, tls) as (address, _workers):
        assert address.startswith("tls://")
        _wait_for_workers(address, 1, security)
        batch = _batch(experiment, out, address, config)
        _stdout, stderr = batch.communicate(timeout=900)
    assert batch.returncode == 0, stderr
    assert _statuses(out) == ["complete", "complete"]
