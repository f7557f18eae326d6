"""``hule-viz serve`` wiring: the page and the API share one job manager and one live session."""

from __future__ import annotations

import time

import httpx
from _net import free_port

from hule_viz.config import SessionConfig
from hule_viz.server.app import ServeApp
from hule_viz.session import Session


def test_the_page_and_the_api_share_the_job_manager_and_the_session() -> None:
    cfg = SessionConfig(controller="impedance", t_f=1.0, t_reg=0.2)
    app = ServeApp(
        "127.0.0.1",
        free_port(),
        free_port(),
        session=Session(cfg, live=True),
        start_paused=True,
    )
    app.start()
    try:
        assert app.api is not None
        ctx = app.api.app.state.ctx
        assert ctx.jobs is app.jobs  # the API's sweeps and the page's are one list
        # a job the page starts is listed by the API
        job = app.jobs.submit("zwidth", {"source": "page"}, lambda progress: {"points": []})
        with httpx.Client(base_url=str(app.api_url), timeout=10) as c:
            while c.get(f"/api/jobs/{job.id}").json()["status"] in ("queued", "running"):
                time.sleep(0.01)
            assert [j["job"] for j in c.get("/api/jobs").json()] == [job.id]
            # a parameter the API changes is the page's session's
            assert c.patch("/api/sessions/live/params", json={"k_e": 1500.0}).status_code == 200
        assert app.runtime.params()["k_e"] == 1500.0
    finally:
        app.stop()
