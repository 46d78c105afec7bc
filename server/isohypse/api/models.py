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
    created_at: str | None
    updated_at: str | None
    started_at: str | None
    finished_at: str | None
    links: Links

    @classmethod
    def of(cls, ds: Dataset) -> DatasetOut:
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


class DatasetList(BaseModel):
    datasets: list[DatasetOut]


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    workers: int
    building: list[str]
