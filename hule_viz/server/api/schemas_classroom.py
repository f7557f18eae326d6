"""Request and response bodies of the classroom routes (``/api/classroom/...``)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "JoinRequest",
    "JoinResult",
    "LockRequest",
    "Me",
    "ProjectorChoice",
    "PushRequest",
    "PushResult",
    "SessionsChoice",
    "StudentRow",
]

SESSION_IDS = Field(
    default=None,
    max_length=64,
    description="the sandboxes to act on (left out or null: every student's)",
)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class JoinRequest(_Strict):
    """A student joins with the class's code and their name."""

    code: str = Field(min_length=1, max_length=16, description="the 6-character join code")
    name: str = Field(min_length=1, max_length=40, description="the name the teacher sees")


class JoinResult(BaseModel):
    token: str = Field(description="the student's token: Authorization: Bearer <token>")
    session: str | None = Field(description="the student's own sandbox")
    name: str
    page_url: str | None = Field(description="the live page (the token is kept in a cookie)")


class Me(BaseModel):
    role: str
    name: str
    session: str | None
    locked: bool
    projected: str | None


class StudentRow(BaseModel):
    """One row of the teacher's dashboard."""

    name: str
    session: str | None
    plant: str | None = None
    element: str | None = None
    k_e: float | None = Field(default=None, description="wall stiffness [N/m]")
    b_e: float | None = Field(default=None, description="virtual damping [N s/m]")
    m_d: float | None = Field(default=None, description="virtual mass [kg]")
    light: dict[str, Any] | None = Field(default=None, description="state, energy, text")
    E_c: float | str | None = Field(default=None, description="port energy [J]")
    E_meas: float | str | None = Field(default=None, description="measured energy [J]")
    f_c: float | str | None = Field(default=None, description="contact force [N]")
    t: float | None = Field(default=None, description="simulated time [s]")
    page: bool = Field(description="a browser shows the sandbox now")
    locked: bool
    projected: bool
    last_seen: float = Field(description="last request or page event [Unix s]")
    address: str


class ProjectorChoice(_Strict):
    session: str | None = Field(max_length=64, description="the session shown (null: none)")


class SessionsChoice(_Strict):
    sessions: list[str] | None = SESSION_IDS


class LockRequest(_Strict):
    locked: bool = Field(description="true: the students' controls refuse changes")
    sessions: list[str] | None = SESSION_IDS


class PushRequest(_Strict):
    """A preset or a lesson (optionally its next step) to put the sandboxes on."""

    preset: str | None = Field(default=None, max_length=64, description="a preset id")
    lesson: str | None = Field(default=None, max_length=64, description="a lesson id")
    then: bool = Field(default=False, description="the lesson's next step")
    sessions: list[str] | None = SESSION_IDS


class PushResult(BaseModel):
    applied: list[str]
    failed: dict[str, str]
