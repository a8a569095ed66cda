"""The designer's server started in a thread for tests, and a small JSON client for it."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request
from contextlib import contextmanager
from functools import cache

from retarget.design import session as designer
from retarget.design.webapp import make_server
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario


@cache
def cmu_nao_sequence():
    """The shipped CMU fall retargeted onto the NAO (the designer's usual start)."""
    return retarget_file(shipped_clip(), load_robot("nao"))


@contextmanager
def running(session: designer.Session):
    """Yield the base URL of a designer server for `session` on a free local port."""
    server = make_server(session, 0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def nao_session(out, name: str = "push-back") -> designer.Session:
    return designer.new_session(load_robot("nao"), cmu_nao_sequence(), scenario(name), out)


def call(base: str, method: str, path: str, body: dict | None = None, timeout: float = 120.0) -> tuple[int, dict]:
    """(HTTP status, JSON answer) of one API call."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(base + path, data=data, method=method, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as res:
            return res.status, json.loads(res.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())
