"""Who may join a run, and what each member may say: Zenoh's own user/password authentication
and access control on the router the launcher hosts.

Per run the launcher draws a random password for each service (`credentials`), hands each
service its own through the service's stdin (never the command line, which any local user can
read in /proc/<pid>/cmdline), and opens its router with

  - `transport/auth/usrpwd`: a dictionary of those users, in a file only the launcher can read,
    deleted once the router has read it. A link without the right user and password is refused
    at the handshake, so a stranger who knows the endpoint and the run id can neither publish
    nor subscribe (Zenoh's usrpwd exchange is a challenge-response: the password never crosses
    the link).
  - `access_control`, default deny: a member publishes only on its own component's keys
    (`ditch/<run>/<component>/**`) and declares only its own liveliness token; every member may
    subscribe to the run's keys and receives them. So the body cannot forge fluid loads, nor
    the rotor a stop of the run: each service accepts a key only from the component owning it.

With `ditch run --tls` every link is also TLS with mutual authentication: the launcher makes a
certificate authority for the run, a certificate for its router and one per service (common
name = the component), all in memory; each service gets the CA and its own key and certificate
through stdin, the same way as its password (Zenoh takes them base64-encoded in its config, so
no key file exists). Access control then binds each subject to its user name and its
certificate's common name both. A link without a certificate of the run's CA is refused in the
TLS handshake, before Zenoh's own.

Across hosts (`ditch run --router tls/HOST:PORT --tls-dir DIR`) the services join a Zenoh router
of the user's, with the same three locks: `ditch tls init DIR --host HOST` writes a certificate
authority, a router certificate naming HOST, a certificate and a password per component, and
`router.json5`, a zenohd configuration that listens on TLS with mutual authentication, checks
the passwords and applies the same access control for every run (`ditch/*/<component>/**`).
The folder and its files are the user's alone (0700 / 0600); the launcher reads them and hands
each service only its own key and password, through stdin. One folder is one trust domain:
every run on that router shares its certificates, so a member of one run could publish its own
component's keys in another run there (give each project or team its own folder and router).
The certificates are valid for TLS_DIR_DAYS; `ditch run` says when they have expired.
"""
import base64
import datetime
import json
import os
import secrets
import tempfile

from . import keys

LAUNCHER = "launcher"


def credentials(components) -> dict:
    """{component: {"user", "password"}} for one run: fresh random passwords (256 bits)."""
    return {c: {"user": c, "password": secrets.token_urlsafe(32)}
            for c in [LAUNCHER, *components]}


COMPONENTS = ("recorder", "sph", "body", "rotor")   # every service a run may start


def pki(components, hosts=(), server: str = LAUNCHER, days: float = 7.0) -> dict:
    """Certificates: {"ca": PEM, server: (key PEM, cert PEM), component: (key, cert)}; the
    server's (a run's router: the launcher) is the one with server authentication.
    ECDSA P-256, valid from five minutes ago for `days`; the router's names localhost and
    127.0.0.1 (and `hosts`, names or addresses), each service's is a client certificate with
    its component as common name."""
    import ipaddress
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)

    def name(cn):
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def builder(subject, key):
        return (x509.CertificateBuilder().subject_name(subject).issuer_name(ca_name)
                .public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(now - datetime.timedelta(minutes=5))
                .not_valid_after(now + datetime.timedelta(days=days)))

    def pem(key, cert):
        return (key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                  serialization.NoEncryption()).decode(),
                cert.public_bytes(serialization.Encoding.PEM).decode())

    ca_key, ca_name = ec.generate_private_key(ec.SECP256R1()), name("ditchsim run CA")
    ca = (builder(ca_name, ca_key)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                       content_commitment=False, key_encipherment=False,
                                       data_encipherment=False, key_agreement=False,
                                       encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    out = {"ca": ca.public_bytes(serialization.Encoding.PEM).decode()}
    for cn in [server, *components]:
        key = ec.generate_private_key(ec.SECP256R1())
        is_server = cn == server
        def host_name(h):
            try:
                return x509.IPAddress(ipaddress.ip_address(h.strip("[]")))
            except ValueError:
                return x509.DNSName(h.encode("idna").decode("ascii"))
        alt = ([host_name(h) for h in ("localhost", "127.0.0.1", *hosts)] if is_server
               else [x509.DNSName(cn)])
        usage = ExtendedKeyUsageOID.SERVER_AUTH if is_server else ExtendedKeyUsageOID.CLIENT_AUTH
        cert = (builder(name(cn), key)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.SubjectAlternativeName(alt), critical=False)
                .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
                .sign(ca_key, hashes.SHA256()))
        out[cn] = pem(key, cert)
    return out


def _b64(text: str) -> str:
    return base64.b64encode(text.encode()).decode()


def tls_client(ca: str, key: str, cert: str) -> dict:
    """A service's `transport/link/tls` config: trust the run's CA, present its certificate."""
    return {"root_ca_certificate_base64": _b64(ca), "connect_private_key_base64": _b64(key),
            "connect_certificate_base64": _b64(cert), "enable_mtls": True}


def access_control(run_id: str, components, tls: bool = False) -> dict:
    """The router's access-control configuration for a run (Zenoh 1.x `access_control`)."""
    run = keys.run_keys(run_id)
    rules = [
        # what every member may do: subscribe to the run's keys (and their liveliness), and
        # receive what the router forwards on them
        {"id": "members-listen", "permission": "allow", "flows": ["ingress"],
         "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
         "key_exprs": [run]},
        {"id": "members-receive", "permission": "allow", "flows": ["egress"],
         "messages": ["put", "declare_subscriber", "liveliness_token",
                      "declare_liveliness_subscriber"],
         "key_exprs": [run]},
    ]
    policies = []
    for c in components:
        rules.append({"id": f"{c}-publishes", "permission": "allow", "flows": ["ingress"],
                      "messages": ["put"], "key_exprs": [f"{keys.PREFIX}/{run_id}/{c}/**"]})
        rules.append({"id": f"{c}-alive", "permission": "allow", "flows": ["ingress"],
                      "messages": ["liveliness_token"],
                      "key_exprs": [keys.liveliness_key(run_id, c)]})
        policies.append({"subjects": [c],
                         "rules": ["members-listen", "members-receive", f"{c}-publishes",
                                   f"{c}-alive"]})
    # with TLS a subject is the user name and the certificate's common name, both
    subjects = [dict({"id": c, "usernames": [c]}, **({"cert_common_names": [c]} if tls else {}))
                for c in components]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def secure_router(conf, run_id: str, creds: dict, certs: dict = None):
    """Add authentication and access control (and with certs, from `pki`, mutual TLS) to the
    launcher's router config; returns a function to call once the router is open (it deletes
    the dictionary file)."""
    members = [c for c in creds if c != LAUNCHER]
    folder = tempfile.mkdtemp(prefix="ditch-auth-")  # 0700: only this user
    path = os.path.join(folder, "users")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write("".join(f"{creds[c]['user']}:{creds[c]['password']}\n" for c in members))
    def forget():
        try:
            os.unlink(path)
            os.rmdir(folder)
        except OSError:
            pass

    me = creds[LAUNCHER]
    try:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(
            {"user": me["user"], "password": me["password"], "dictionary_file": path}))
        conf.insert_json5("access_control", json.dumps(access_control(run_id, members, bool(certs))))
        if certs:
            key, cert = certs[LAUNCHER]
            conf.insert_json5("transport/link/tls", json.dumps(
                {"root_ca_certificate_base64": _b64(certs["ca"]),
                 "listen_private_key_base64": _b64(key), "listen_certificate_base64": _b64(cert),
                 "enable_mtls": True}))
    except BaseException:  # the passwords must not outlive a failed start
        forget()
        raise
    return forget


# --- a TLS folder for a router of the user's (runs across hosts) ----------------------------

TLS_DIR_DAYS = 3 * 365   # a `tls init` folder's certificates (a run's own: 7 days)


def _write_private(path: str, text: str) -> None:
    """A new file only this user can read (never through a link, never an old file's mode)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)


def init_tls_dir(folder, hosts=(), listen: str = "") -> list:
    """Write a run-independent security folder for a user's Zenoh router: ca.pem, <name>.key /
    <name>.pem for the router ("launcher" is the launcher's client certificate) and every
    component, `users` (name:password per component) and router.json5 (zenohd: TLS listen on
    `listen`, default tls/0.0.0.0:7447, mutual TLS, the passwords, access control for any run).
    Returns the files written. Refuses a folder that already holds a CA (it would orphan the
    certificates handed out from it)."""
    folder = os.path.abspath(folder)
    if os.path.exists(folder) and os.listdir(folder):
        raise FileExistsError(f"{folder} is not empty (a tls folder is made new, and never over "
                              f"a certificate authority already handed out)")
    hosts = [h for h in hosts if h.strip()]
    for h in hosts:
        try:
            h.strip("[]").encode("idna")
        except UnicodeError:
            raise ValueError(f"--host {h!r} is not a host name or address") from None
    # the router is the server; the launcher joins it as a client like every service
    certs = pki([LAUNCHER, *COMPONENTS], hosts, server="router", days=TLS_DIR_DAYS)
    os.makedirs(folder, mode=0o700, exist_ok=True)
    os.chmod(folder, 0o700)  # a folder we made, or an empty one given to us
    router_key, router_cert = certs["router"]
    creds = credentials(COMPONENTS)
    out = []

    def put(name, text, private=True):
        p = os.path.join(folder, name)
        if private:
            _write_private(p, text)
        else:
            with open(p, "x") as f:
                f.write(text)
        out.append(p)
    put("ca.pem", certs["ca"], private=False)
    put("router.key", router_key)
    put("router.pem", router_cert, private=False)
    for name in [LAUNCHER, *COMPONENTS]:
        key, cert = certs[name]
        put(f"{name}.key", key)
        put(f"{name}.pem", cert, private=False)
    put("users", "".join(f"{c}:{creds[c]['password']}\n" for c in [LAUNCHER, *COMPONENTS]))
    acl = access_control("*", [LAUNCHER, *COMPONENTS], tls=True)
    conf = {"mode": "router", "listen": {"endpoints": [listen or "tls/0.0.0.0:7447"]},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {"link": {"tls": {
                "root_ca_certificate": os.path.join(folder, "ca.pem"),
                "listen_private_key": os.path.join(folder, "router.key"),
                "listen_certificate": os.path.join(folder, "router.pem"),
                "enable_mtls": True}},
                "auth": {"usrpwd": {"dictionary_file": os.path.join(folder, "users")}}},
            "access_control": acl}
    put("router.json5", json.dumps(conf, indent=2))
    return out


def load_tls_dir(folder, components) -> dict:
    """{component: {"user", "password", "tls"}} for the launcher and `components`, from a
    folder `init_tls_dir` wrote; raises ValueError naming what is missing."""
    folder = os.path.abspath(folder)

    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    def read(name):
        try:
            with open(os.path.join(folder, name), encoding="utf-8") as f:
                return f.read()
        except (OSError, UnicodeError) as e:
            raise ValueError(f"--tls-dir {folder}: cannot read {name} "
                             f"({getattr(e, 'strerror', None) or e}); make the folder with "
                             f"`ditch tls init {folder}`") from None

    def cert(name):
        text = read(name)
        try:
            c = x509.load_pem_x509_certificate(text.encode())
        except ValueError as e:
            raise ValueError(f"--tls-dir {folder}: {name} is not a PEM certificate ({e})") from None
        if c.not_valid_after_utc < datetime.datetime.now(datetime.timezone.utc):
            raise ValueError(f"--tls-dir {folder}: {name} expired on {c.not_valid_after_utc:%Y-%m-%d}"
                             f"; make a new folder with `ditch tls init` and restart the router")
        return text

    def key(name):
        text = read(name)
        try:
            serialization.load_pem_private_key(text.encode(), password=None)
        except (ValueError, TypeError) as e:
            raise ValueError(f"--tls-dir {folder}: {name} is not an unencrypted PEM private key "
                             f"({e})") from None
        return text
    ca = cert("ca.pem")
    users = dict(line.split(":", 1) for line in read("users").split() if ":" in line)
    out = {}
    for c in [LAUNCHER, *components]:
        if not users.get(c):
            raise ValueError(f"--tls-dir {folder}: no password for {c!r} in users")
        out[c] = {"user": c, "password": users[c],
                  "tls": tls_client(ca, key(f"{c}.key"), cert(f"{c}.pem"))}
    return out
