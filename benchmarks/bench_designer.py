"""Benchmark: how long the fall designer's page waits for one "Run fall" (simulate, score, playback poses, JSON
over HTTP) and for one posture update while a slider moves, against `retarget score`'s own simulate-and-score of
the same sequence measured in the same run. Run `python benchmarks/bench_designer.py`."""

from __future__ import annotations

import json
import sys
import threading
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from bench_sim import timed  # noqa: E402  (benchmarks/ is on the path when run as a script)
from designer_fixtures import nao_session  # noqa: E402

from retarget.damage.evaluate import evaluate_named  # noqa: E402
from retarget.design import session as designer  # noqa: E402
from retarget.design.webapp import make_server  # noqa: E402


def main() -> None:
    import tempfile

    s = nao_session(Path(tempfile.mkdtemp()) / "design")
    server = make_server(s, 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"

    def post(path: str, body: dict) -> bytes:
        req = urllib.request.Request(base + path, data=json.dumps(body).encode(), method="POST")
        with urllib.request.urlopen(req) as res:
            return res.read()

    post("/api/run", {})  # warm: models, baseline
    n = 10
    t_run = timed(lambda: post("/api/run", {}), n)
    size = len(post("/api/run", {}))
    seq = designer.current_sequence(s)
    t_score = timed(lambda: evaluate_named(s.robot, s.scen, seq, "sequence"), n)
    q = s.targets[1].tolist()
    t_pose = timed(lambda: post("/api/posture", {"q": q}), 50)
    print(f"Run fall (3 s NAO fall after a push), page round trip: {t_run * 1000:.0f} ms median of {n}, "
          f"{size / 1e6:.2f} MB of JSON")
    print(f"simulate + score alone (as retarget score): {t_score * 1000:.0f} ms; page overhead ratio "
          f"{t_run / t_score:.2f}")
    print(f"posture update while a slider moves: {t_pose * 1000:.1f} ms median of 50")
    server.shutdown()


if __name__ == "__main__":
    main()
