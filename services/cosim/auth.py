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

Across hosts (`ditch run --router`) the services join the user's router, whose security is that
router's own configuration (TLS and usrpwd are configured there, not by us).
"""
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


def access_control(run_id: str, components) -> dict:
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
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": [{"id": c, "usernames": [c]} for c in components],
            "policies": policies}


def secure_router(conf, run_id: str, creds: dict):
    """Add authentication and access control to the launcher's router config; returns a
    function to call once the router is open (it deletes the dictionary file)."""
    members = [c for c in creds if c != LAUNCHER]
    folder = tempfile.mkdtemp(prefix="ditch-auth-")  # 0700: only this user
    path = os.path.join(folder, "users")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write("".join(f"{creds[c]['user']}:{creds[c]['password']}\n" for c in members))
    me = creds[LAUNCHER]
    conf.insert_json5("transport/auth/usrpwd", json.dumps(
        {"user": me["user"], "password": me["password"], "dictionary_file": path}))
    conf.insert_json5("access_control", json.dumps(access_control(run_id, members)))

    def forget():
        try:
            os.unlink(path)
            os.rmdir(folder)
        except OSError:
            pass
    return forget
