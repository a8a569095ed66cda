"""The fall designer's local web server: the page (retarget/web/, no network needed) and a JSON API on
127.0.0.1 only.

API (JSON in, JSON out; an expected error answers 400 with {"error": message}, a bug 500, and the server
keeps running):

- GET  /api/robot              joints, shapes, valuable parts, scenarios
- GET  /api/design             keyframes (times s, targets rad), scenario, output folder
- PUT  /api/design             {"times": [...], "targets": [[...]]}: replace the keyframes (checked)
- POST /api/posture            {"q": [...]}: shape poses of the robot standing in posture q
- PUT  /api/scenario           {"name", "push_speed"?, "friction"?}
- POST /api/run                simulate and score: damage, previous run, no-reaction baseline, playback
- POST /api/save               {"name": "x.json"}: the sequence file, in the output folder
- POST /api/export             {"name": "x.csv" | "x.naoqi.json"}
- POST /api/load               {"name": "x.json" | "x.bvh", "text": file contents}: start from a file
- POST /api/optimize           {"budget": N}: hand the design to the optimizer (background)
- GET  /api/optimize           its progress; POST /api/optimize/take loads its best fall
"""

from __future__ import annotations

import json
import sys
import tempfile
import traceback
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

from retarget.design import session as designer
from retarget.errors import RetargetError

HOST = "127.0.0.1"
STATIC = {"/": ("index.html", "text/html; charset=utf-8"), "/app.js": ("app.js", "text/javascript"),
          "/view3d.js": ("view3d.js", "text/javascript"), "/app.css": ("app.css", "text/css")}
MAX_BODY = 64 * 1024 * 1024  # bytes: a BVH upload may be large, not larger


def sequence_from_upload(s: designer.Session, name: str, text: str):
    """A fall sequence from an uploaded file: a sequence file (.json) or a BVH whose first fall is retargeted."""
    from retarget.retargeting.sequence import load_sequence

    suffix = Path(name or "").suffix.lower()
    if suffix not in (".json", ".bvh"):
        raise RetargetError(f"cannot start from {name!r}", fix="load a fall sequence (.json) or a BVH file (.bvh)")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / Path(name).name
        path.write_text(text)
        if suffix == ".json":
            return load_sequence(path)
        from retarget.retargeting.pipeline import retarget_file

        return retarget_file(path, s.robot)


def _routes(s: designer.Session) -> dict[tuple[str, str], Callable[[dict], Any]]:
    def design(_: dict) -> dict:
        return {"times": s.times.tolist(), "targets": s.targets.tolist(), "scenario": s.scen.as_dict(),
                "out": str(s.out.resolve())}

    def put_design(b: dict) -> dict:
        designer.set_keyframes(s, b.get("times"), b.get("targets"))
        return design(b)

    def put_scenario(b: dict) -> dict:
        designer.set_scenario(s, str(b.get("name")), b.get("push_speed"), b.get("friction"))
        return design(b)

    def load(b: dict) -> dict:
        designer.load(s, sequence_from_upload(s, str(b.get("name", "")), str(b.get("text", ""))))
        return design(b)

    def start_opt(b: dict) -> dict:
        designer.start_optimizer(s, int(b.get("budget", 300)))
        return designer.optimizer_status(s)

    def take(b: dict) -> dict:
        designer.take_optimized(s)
        return design(b)

    return {
        ("GET", "/api/robot"): lambda _: designer.robot_description(s),
        ("GET", "/api/design"): design,
        ("PUT", "/api/design"): put_design,
        ("POST", "/api/posture"): lambda b: {"poses": designer.posture(s, _floats(b.get("q"), s.robot.n))},
        ("PUT", "/api/scenario"): put_scenario,
        ("POST", "/api/run"): lambda _: designer.run(s),
        ("POST", "/api/save"): lambda b: {"path": str(designer.save(s, str(b.get("name", ""))).resolve())},
        ("POST", "/api/export"): lambda b: {"path": str(designer.export(s, str(b.get("name", ""))).resolve())},
        ("POST", "/api/load"): load,
        ("POST", "/api/optimize"): start_opt,
        ("GET", "/api/optimize"): lambda _: designer.optimizer_status(s),
        ("POST", "/api/optimize/take"): take,
    }


def _floats(v: Any, n: int) -> list[float]:
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, int | float) for x in v):
        raise RetargetError(f"a posture is a list of {n} joint angles (rad)")
    return [float(x) for x in v]


def make_server(session: designer.Session, port: int = 8765, *, quiet: bool = True) -> ThreadingHTTPServer:
    """The designer's HTTP server on 127.0.0.1:`port` (0: any free port); call serve_forever() on it."""
    routes = _routes(session)
    web = resources.files("retarget.design") / "web"

    class Handler(BaseHTTPRequestHandler):
        server_version = "retarget-design"

        def log_message(self, fmt: str, *args: Any) -> None:
            if not quiet:
                super().log_message(fmt, *args)

        def _send(self, status: int, body: bytes, ctype: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: int, obj: Any) -> None:
            self._send(status, json.dumps(_clean(obj), allow_nan=False).encode(), "application/json")

        def _handle(self, method: str) -> None:
            path = self.path.split("?", 1)[0]
            if method == "GET" and path in STATIC:
                fname, ctype = STATIC[path]
                return self._send(200, (web / fname).read_bytes(), ctype)
            route = routes.get((method, path))
            if route is None:
                return self._json(404, {"error": f"no such page or API: {method} {path}"})
            try:
                n = int(self.headers.get("Content-Length") or 0)
                if n > MAX_BODY:
                    raise RetargetError(f"request of {n} bytes is too large (at most {MAX_BODY})")
                raw = self.rfile.read(n) if n else b""
                try:
                    body = json.loads(raw) if raw else {}
                except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                    raise RetargetError(f"the request is not valid JSON: {exc}") from None
                if not isinstance(body, dict):
                    raise RetargetError("the request must be a JSON object")
                self._json(200, route(body))
            except RetargetError as exc:
                self._json(HTTPStatus.BAD_REQUEST, {"error": exc.render()})
            except Exception as exc:  # noqa: BLE001 - a bug: reported, logged, and the server keeps running
                traceback.print_exc(file=sys.stderr)
                self._json(HTTPStatus.INTERNAL_SERVER_ERROR,
                           {"error": f"internal error ({type(exc).__name__}: {exc}); the server's terminal has "
                                     "the details"})

        def do_GET(self) -> None:  # noqa: N802 - http.server's names
            self._handle("GET")

        def do_POST(self) -> None:  # noqa: N802
            self._handle("POST")

        def do_PUT(self) -> None:  # noqa: N802
            self._handle("PUT")

    server = ThreadingHTTPServer((HOST, port), Handler)
    server.daemon_threads = True
    return server


def _clean(o: Any) -> Any:
    """Plain JSON values: numpy arrays and numbers, paths, tuples; NaN and infinity become null."""
    import numpy as np

    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple | np.ndarray):
        return [_clean(x) for x in o]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not np.isfinite(o):
        return None
    if isinstance(o, Path):
        return str(o)
    return o
