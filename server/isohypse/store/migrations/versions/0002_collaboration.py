"""Collaboration: dataset visibility, keys (shares), marks, replies, saved views, changes.

Revision ID: 0002
Revises: 0001
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def _ts(name: str, nullable: bool = False) -> sa.Column:  # type: ignore[type-arg]
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def _dataset_id() -> sa.Column:  # type: ignore[type-arg]
    return sa.Column("dataset_id", sa.String(32),
                     sa.ForeignKey("datasets.id", ondelete="CASCADE"), nullable=False)


def upgrade() -> None:
    with op.batch_alter_table("datasets") as batch:
        batch.add_column(sa.Column("visibility", sa.String(16), nullable=False,
                                   server_default="private"))
    # Datasets made before keys existed have no owner key: keep them visible
    # (the operator or --public manages them) rather than locking them away.
    op.execute("UPDATE datasets SET visibility = 'public'")
    op.create_table(
        "shares",
        sa.Column("id", sa.String(32), primary_key=True),
        _dataset_id(),
        sa.Column("role", sa.String(8), nullable=False),
        sa.Column("label", sa.String(200), nullable=False),
        sa.Column("key_hash", sa.String(64), nullable=False, unique=True),
        _ts("created_at"), _ts("expires_at", True), _ts("revoked_at", True),
    )
    op.create_index("ix_shares_dataset_id", "shares", ["dataset_id"])
    op.create_table(
        "annotations",
        sa.Column("id", sa.String(32), primary_key=True),
        _dataset_id(),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("coordinates", sa.JSON(), nullable=False),
        sa.Column("title", sa.String(200), nullable=False),
        sa.Column("note", sa.Text(), nullable=False),
        sa.Column("category", sa.String(32), nullable=False),
        sa.Column("properties", sa.JSON(), nullable=False),
        sa.Column("author", sa.String(120), nullable=False),
        sa.Column("share_id", sa.String(32), nullable=True),
        _ts("created_at"), _ts("updated_at"),
        sa.Column("version", sa.Integer(), nullable=False),
    )
    op.create_index("ix_annotations_dataset_id", "annotations", ["dataset_id"])
    op.create_table(
        "replies",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("annotation_id", sa.String(32),
                  sa.ForeignKey("annotations.id", ondelete="CASCADE"), nullable=False),
        _dataset_id(),
        sa.Column("author", sa.String(120), nullable=False),
        sa.Column("share_id", sa.String(32), nullable=True),
        sa.Column("text", sa.Text(), nullable=False),
        _ts("created_at"),
    )
    op.create_index("ix_replies_annotation_id", "replies", ["annotation_id"])
    op.create_index("ix_replies_dataset_id", "replies", ["dataset_id"])
    op.create_table(
        "saved_views",
        sa.Column("id", sa.String(32), primary_key=True),
        _dataset_id(),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("state", sa.Text(), nullable=False),
        sa.Column("marks", sa.JSON(), nullable=True),
        sa.Column("author", sa.String(120), nullable=False),
        _ts("created_at"), _ts("updated_at"),
        sa.Column("version", sa.Integer(), nullable=False),
    )
    op.create_index("ix_saved_views_dataset_id", "saved_views", ["dataset_id"])
    op.create_table(
        "changes",
        sa.Column("seq", sa.Integer(), primary_key=True, autoincrement=True),
        _dataset_id(),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("entity_id", sa.String(32), nullable=False),
        sa.Column("data", sa.JSON(), nullable=False),
        sa.Column("author", sa.String(120), nullable=False),
        _ts("created_at"),
    )
    op.create_index("ix_changes_dataset_id", "changes", ["dataset_id"])


def downgrade() -> None:
    for table in ("changes", "saved_views", "replies", "annotations", "shares"):
        op.drop_table(table)
    with op.batch_alter_table("datasets") as batch:
        batch.drop_column("visibility")
