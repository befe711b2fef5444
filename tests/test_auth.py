"""Authenticated runs (issue 15): only the processes the launcher started can publish or
subscribe on a run's keys, and each publishes only on its own component's keys."""
import json
import threading
import time

import pytest
import zenoh

from services.cosim import auth, keys, transport
from services.cosim.launcher import launch
from services.logs.read import records

RUN = "rtest"


def _client(endpoint, user=None, password=None, tls=None):
    c = transport.config(connect=[endpoint], mode="client",
                         auth={"user": user, "password": password} if user else None, tls=tls)
    c.insert_json5("connect/timeout_ms", "2000")
    c.insert_json5("connect/exit_on_failure", "true")
    return zenoh.open(c)


def _router(certs=None):
    creds = auth.credentials(["sph", "body", "recorder"])
    port = transport.free_port()
    conf = transport.config(listen=[transport.endpoint(port, tls=bool(certs))], mode="router")
    forget = auth.secure_router(conf, RUN, creds, certs)
    session = zenoh.open(conf)
    forget()
    heard = []
    sub = session.declare_subscriber(keys.run_keys(RUN),
                                     lambda s: heard.append((str(s.key_expr), s.payload.to_bytes())))
    return session, sub, transport.endpoint(port, tls=bool(certs)), creds, heard


@pytest.fixture
def router():
    session, sub, endpoint, creds, heard = _router()
    yield endpoint, creds, heard
    sub.undeclare()
    session.close()


@pytest.fixture
def tls_router():
    certs = auth.pki(["sph", "body", "recorder"])
    session, sub, endpoint, creds, heard = _router(certs)
    yield endpoint, creds, heard, certs
    sub.undeclare()
    session.close()


def test_over_tls_a_password_without_the_runs_certificate_is_refused(tls_router):
    endpoint, creds, heard, certs = tls_router
    pw = creds["sph"]["password"]
    with pytest.raises(zenoh.ZError):  # trusts the CA but shows no certificate
        _client(endpoint, "sph", pw, tls={"root_ca_certificate_base64": auth._b64(certs["ca"])})
    other = auth.pki(["sph"])  # a certificate, but of another CA
    with pytest.raises(zenoh.ZError):
        _client(endpoint, "sph", pw, tls=auth.tls_client(certs["ca"], *other["sph"]))
    with pytest.raises(zenoh.ZError):  # the right certificate, a wrong password
        _client(endpoint, "sph", pw + "x", tls=auth.tls_client(certs["ca"], *certs["sph"]))
    # the right certificate and password join, and publish on their own keys
    sph = _client(endpoint, "sph", pw, tls=auth.tls_client(certs["ca"], *certs["sph"]))
    # body's certificate with sph's password: in, but it is no subject of the run (a subject
    # is the user name and the certificate's common name both), so it may publish nothing
    mixed = _client(endpoint, "sph", pw, tls=auth.tls_client(certs["ca"], *certs["body"]))
    try:
        time.sleep(0.3)
        sph.put(keys.key(RUN, "sph", "loads"), b"sph's own")
        mixed.put(keys.key(RUN, "sph", "progress"), b"forged")
        _settle(lambda: len(heard) >= 1)
        time.sleep(0.3)
        assert heard == [(keys.key(RUN, "sph", "loads"), b"sph's own")]
    finally:
        sph.close()
        mixed.close()


def _settle(pred, timeout=3.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and not pred():
        time.sleep(0.05)


def test_a_stranger_or_a_wrong_password_cannot_join(router):
    endpoint, creds, _ = router
    with pytest.raises(zenoh.ZError):
        _client(endpoint)
    with pytest.raises(zenoh.ZError):
        _client(endpoint, "sph", creds["sph"]["password"] + "x")
    with pytest.raises(zenoh.ZError):
        _client(endpoint, "stranger", creds["sph"]["password"])


def test_a_member_publishes_only_on_its_own_keys(router):
    endpoint, creds, heard = router
    sph = _client(endpoint, "sph", creds["sph"]["password"])
    body = _client(endpoint, "body", creds["body"]["password"])
    rec = _client(endpoint, "recorder", creds["recorder"]["password"])
    try:
        got = []
        rec.declare_subscriber(keys.run_keys(RUN), lambda s: got.append(str(s.key_expr)))
        time.sleep(0.3)
        sph.put(keys.key(RUN, "sph", "loads"), b"sph's own")
        body.put(keys.key(RUN, "body", "state"), b"body's own")
        body.put(keys.key(RUN, "sph", "progress"), b"forged")            # not its component
        body.put(keys.key(RUN, "launcher", "control"), b"forged stop")   # nor the launcher's
        rec.put(keys.key(RUN, "sph", "loads"), b"forged")
        _settle(lambda: len(heard) >= 2 and len(got) >= 2)
        time.sleep(0.3)
        assert sorted(heard) == [(keys.key(RUN, "body", "state"), b"body's own"),
                                 (keys.key(RUN, "sph", "loads"), b"sph's own")]
        # the recorder hears members through the router (its own put is local to it)
        assert keys.key(RUN, "sph", "progress") not in got
        assert keys.key(RUN, "launcher", "control") not in got
        assert {keys.key(RUN, "sph", "loads"), keys.key(RUN, "body", "state")} <= set(got)
    finally:
        for s in (sph, body, rec):
            s.close()


@pytest.mark.parametrize("tls", [False, True])
def test_a_stranger_cannot_touch_a_live_run_and_the_run_goes_on(tmp_path, tls):
    """The real launcher: a stranger who has the endpoint and the run id (router.json says both)
    cannot join to publish a forged end or read a message; the run finishes unharmed."""
    box = {}
    th = threading.Thread(target=lambda: box.update(res=launch(
        "floating-cube-2d", {"sph.dp": 1.0, "time.end": 12.0}, out_dir=str(tmp_path),
        quiet=True, tls=tls)))
    th.start()
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and not list(tmp_path.glob("*/router.json")):
            time.sleep(0.1)
        info = json.loads(next(tmp_path.glob("*/router.json")).read_text())
        assert info["authenticated"] and info["tls"] == tls
        assert info["endpoint"].startswith(("tls" if tls else "tcp") + "/127.0.0.1:")
        refused = 0
        for user in (None, "sph", "launcher"):
            try:
                s = _client(info["endpoint"], user, "guess")
            except zenoh.ZError:
                refused += 1
                continue
            s.put(keys.key(info["run_id"], "sph", "progress"), b"\x08\x01")
            s.close()
        assert refused == 3
        assert th.is_alive(), "the run ended before the strangers tried: nothing was shown"
        # nothing secret on the services' command lines (any local user can read those)
        pids = json.loads(next(tmp_path.glob("*/pids.json")).read_text())
        for comp, pid in pids.items():
            try:
                cmd = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
            except OSError:
                continue
            assert cmd[-3:-1] == [comp.encode(), b"-"], cmd
    finally:
        th.join(300)
    res = box["res"]
    assert res.ok, res.message
    recs, complete = records(res.log)
    assert complete
    steps = [r.msg.step for r in recs if r.topic.endswith("/body/state")]
    assert steps == list(range(res.progress["steps"] + 1))


def test_across_hosts_a_router_of_the_users_made_by_tls_init(tmp_path, capsys):
    """`ditch tls init` writes what a user's zenohd needs; a run joins it with --router and
    --tls-dir; a stranger cannot; a member publishes only on its own component's keys."""
    import stat
    from services.cli import main
    folder = tmp_path / "sec"
    port = transport.free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    assert main(["tls", "init", str(folder), "--listen", endpoint]) == 0
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert all(stat.S_IMODE((folder / f).stat().st_mode) == 0o600 for f in ("users", "sph.key"))
    assert main(["tls", "init", str(folder)]) == 2  # never over an existing CA
    capsys.readouterr()
    router = zenoh.open(zenoh.Config.from_file(str(folder / "router.json5")))
    heard = []
    sub = router.declare_subscriber("ditch/**", lambda s: heard.append(str(s.key_expr)))
    try:
        with pytest.raises(zenoh.ZError):
            _client(endpoint)
        creds = auth.load_tls_dir(folder, ["body"])
        body = _client(endpoint, "body", creds["body"]["password"], tls=creds["body"]["tls"])
        try:
            time.sleep(0.3)
            body.put("ditch/rany/sph/progress", b"forged")
            body.put("ditch/rany/body/state", b"own")
            _settle(lambda: heard)
            time.sleep(0.3)
            assert heard == ["ditch/rany/body/state"]
        finally:
            body.close()
        res = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 0.2}, out_dir=str(tmp_path),
                     quiet=True, router=endpoint, tls_dir=str(folder))
        assert res.ok, res.message
        recs, complete = records(res.log)
        steps = [r.msg.step for r in recs if r.topic.endswith("/body/state")]
        assert complete and steps == list(range(res.progress["steps"] + 1))
    finally:
        sub.undeclare()
        router.close()


def test_a_bad_tls_folder_is_exit_2_naming_the_file(tmp_path, capsys):
    from services.cli import main
    folder = tmp_path / "sec"
    assert main(["tls", "init", str(folder), "--host", "router.example", "--host", "[::1]"]) == 0
    (folder / "body.key").chmod(0o600)
    (folder / "body.key").write_text("not a key")
    rc = main(["run", "floating-cube-2d", "--router", "tls/127.0.0.1:1", "--tls-dir", str(folder),
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "body.key" in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()  # refused before any run folder is made
    assert main(["tls", "init", str(tmp_path / "x"), "--listen", "tcp/0.0.0.0:7447"]) == 2
    assert main(["run", "floating-cube-2d", "--tls-dir", str(folder)]) == 2  # no --router
    assert "give --router" in capsys.readouterr().err
