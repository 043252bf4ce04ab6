"""Clusters: a run through a TLS-only scheduler with `--tls-ca-file/--tls-cert/--tls-key`, the
refusals that name the flag, and the LocalCluster's dashboard on loopback."""
from __future__ import annotations

import shutil
import subprocess

import pytest

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.runner import RunError

from .test_runs import chain


@pytest.fixture(scope="module")
def certificate(tmp_path_factory):
    """A self-signed certificate for localhost (its own CA) and its key, PEM."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed (it only makes this test's certificate)")
    d = tmp_path_factory.mktemp("tls")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(d / "key.pem"),
                    "-out", str(d / "cert.pem"), "-days", "1", "-subj", "/CN=localhost",
                    "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1"], check=True, capture_output=True)
    return str(d / "cert.pem"), str(d / "key.pem")


def test_a_run_through_a_tls_scheduler(tmp_path, certificate):
    from distributed import LocalCluster
    from distributed.security import Security

    cert, key = certificate
    sec = Security(tls_ca_file=cert, tls_scheduler_cert=cert, tls_scheduler_key=key, tls_worker_cert=cert,
                   tls_worker_key=key, tls_client_cert=cert, tls_client_key=key, require_encryption=True)
    wf, _ = chain(tmp_path)
    with LocalCluster(n_workers=1, threads_per_worker=1, protocol="tls", security=sec, host="127.0.0.1",
                      dashboard_address=None, processes=True) as cluster:
        assert cluster.scheduler_address.startswith("tls://")
        with pytest.raises(RunError, match="--tls-ca-file"):  # a TLS scheduler and only half the files
            run_workflow(load_workflow(wf), RunOptions(scheduler=cluster.scheduler_address, progress=False,
                                                       tls_cert=cert))
        report = run_workflow(load_workflow(wf), RunOptions(scheduler=cluster.scheduler_address, progress=False,
                                                            tls_ca_file=cert, tls_cert=cert, tls_key=key))
    assert report["stages"]["total"]["ok"] == 1 and not report["errors"]


def test_tls_flags_are_checked(tmp_path, certificate):
    cert, key = certificate
    wf = load_workflow(chain(tmp_path)[0])
    with pytest.raises(RunError, match="not tls://"):
        run_workflow(wf, RunOptions(scheduler="tcp://127.0.0.1:1", tls_ca_file=cert, tls_cert=cert, progress=False))
    with pytest.raises(RunError, match="--tls-key /no/such.pem: no such file"):
        run_workflow(wf, RunOptions(scheduler="tls://127.0.0.1:1", tls_ca_file=cert, tls_cert=cert,
                                    tls_key="/no/such.pem", progress=False))


def test_the_local_dashboard_listens_on_loopback_only():
    from pipeline.dag.cluster import local_cluster

    with local_cluster(1, []) as cluster:
        server = cluster.scheduler.http_server
        hosts = {sock.getsockname()[0] for sock in server._sockets.values()}
    assert hosts and hosts <= {"127.0.0.1"}, hosts
