"""Response schemas of the API (they make ``/openapi.json`` say what comes back)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from ..store import Dataset


class Links(BaseModel):
    view: str = Field(description="The viewer page of this dataset.")
    tileset: str = Field(description="3D Tiles entry point (served once ready).")
    events: str = Field(description="Server-sent events of progress and status.")
    thumbnail: str = Field(description="PNG preview (once the dataset is ready).")
    share: str | None = Field(default=None, description=(
        "The owner's link with the key in its fragment (upload answer only)."))


class DatasetOut(BaseModel):
    id: str
    name: str
    filename: str
    size_bytes: int = Field(description="Size of the uploaded file.")
    status: Literal["queued", "building", "ready", "failed"]
    progress: float = Field(ge=0, le=1)
    stage: str | None = Field(description="What the build is doing now.")
    error: str | None = Field(description="Why the build failed (status failed).")
    summary: dict[str, Any] | None = Field(description="BuildSummary (status ready).")
    origin: str = Field(description="'upload' or 'demo'.")
    visibility: Literal["private", "public"] = Field(
        description="'public': anyone may view (demo datasets); 'private': only with a key.")
    role: Literal["public", "view", "edit", "owner", "admin"] | None = Field(
        default=None, description="The caller's role on this dataset.")
    user: str | None = Field(
        default=None, description="The name the caller's writes record (GET of one dataset only).")
    user_source: Literal["header", "page"] | None = Field(
        default=None, description="'header': taken from the trusted sign-on header; 'page': typed in the page.")
    created_at: str | None
    updated_at: str | None
    started_at: str | None
    finished_at: str | None
    links: Links

    @classmethod
    def of(cls, ds: Dataset, role: str | None = None) -> DatasetOut:
        return cls(
            id=ds.id,
            name=ds.name,
            filename=ds.filename,
            size_bytes=ds.size_bytes,
            status=ds.status,  # type: ignore[arg-type]
            progress=ds.progress,
            stage=ds.stage,
            error=ds.error,
            summary=ds.summary,
            origin=ds.origin,
            visibility=ds.visibility,  # type: ignore[arg-type]
            role=role,  # type: ignore[arg-type]
            created_at=ds.created_at,
            updated_at=ds.updated_at,
            started_at=ds.started_at,
            finished_at=ds.finished_at,
            links=Links(
                view=f"/view/{ds.id}",
                tileset=f"/tiles/{ds.id}/tileset.json",
                events=f"/api/datasets/{ds.id}/events",
                thumbnail=f"/api/datasets/{ds.id}/thumbnail.png",
            ),
        )


class UploadOut(DatasetOut):
    owner_key: str = Field(description=(
        "The owner key, shown this once: keep it (the start page keeps it in the browser)."))


class DatasetList(BaseModel):
    datasets: list[DatasetOut]
    next_cursor: str | None = Field(default=None, description=(
        "Pass as `cursor` for the next page; null on the last page."))


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    workers: int
    building: list[str]


class ShareOut(BaseModel):
    id: str
    role: Literal["view", "edit", "owner"]
    label: str
    created_at: str | None
    expires_at: str | None
    revoked_at: str | None
    active: bool


class ShareCreated(ShareOut):
    key: str = Field(description="The key, shown this once.")
    link: str = Field(description="Viewer link with the key in its fragment.")


class ShareList(BaseModel):
    shares: list[ShareOut]


class ShareIn(BaseModel):
    role: Literal["view", "edit"]
    label: str = Field(min_length=1, max_length=200)
    expires_in_s: int | None = Field(default=None, ge=60, le=10 * 365 * 86400)


class SignedUrlIn(BaseModel):
    path: str = Field(max_length=4000, description=(
        "What to open, relative to the dataset: 'thumbnail.png?w=800&h=600&view=...' "
        "or 'tiles/' (prefix of tileset.json and its tiles)."))
    expires_in_s: int = Field(default=3600, ge=60, le=7 * 86400)


class SignedUrlOut(BaseModel):
    url: str
    expires_at: str
