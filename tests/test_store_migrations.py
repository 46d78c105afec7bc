"""Schema upgrades keep existing data: 0001 -> 0002 (collaboration)."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from sqlalchemy import inspect, text

from isohypse.store.db import alembic_config, make_engine, migrate


def test_upgrade_from_0001_keeps_datasets_visible(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'old.db'}")
    cfg = alembic_config(engine)
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "0001")
    with engine.begin() as conn:
        conn.execute(text(
            "INSERT INTO datasets (id, name, filename, size_bytes, status, progress, options, "
            "origin, attempt, created_at, updated_at) VALUES ('" + "a" * 32 + "', 'old', 'o.ply', "
            "1, 'ready', 1.0, '{}', 'upload', 1, '2026-01-01', '2026-01-01')"))
    migrate(engine)
    with engine.connect() as conn:
        vis = conn.execute(text("SELECT visibility FROM datasets")).scalar_one()
    # made before keys existed, it has no owner key: it stays reachable
    assert vis == "public"
    tables = set(inspect(engine).get_table_names())
    assert {"shares", "annotations", "replies", "saved_views", "changes"} <= tables
    with engine.begin() as conn:  # new datasets default to private
        conn.execute(text(
            "INSERT INTO datasets (id, name, filename, size_bytes, status, progress, options, "
            "origin, attempt, created_at, updated_at) VALUES ('" + "b" * 32 + "', 'new', 'n.ply', "
            "1, 'queued', 0.0, '{}', 'upload', 0, '2026-01-01', '2026-01-01')"))
        vis = conn.execute(text("SELECT visibility FROM datasets WHERE name = 'new'")).scalar_one()
    assert vis == "private"
    engine.dispose()
