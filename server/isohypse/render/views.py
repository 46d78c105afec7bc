"""What a picture's ``view`` names: a view state, or a saved view with its marks.

The thumbnail route and ``isohypse render`` take ``view`` either as the
viewer's URL-hash state (``v1;...``) or as the 32-hex id of a saved view
(docs/collaboration.md, "Saved views"). A saved view brings its state and
its marks: every mark of the dataset when its ``marks`` is null, else those
it lists, in the store's order (oldest first), as the viewer draws them.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any, Protocol

from ..errors import NotFound

_SAVED_VIEW_ID = re.compile(r"^[0-9a-fA-F]{32}$")


class _Record(Protocol):
    id: str

    def to_dict(self) -> dict[str, Any]: ...


class _SavedView(Protocol):
    state: str
    marks: list[str] | None


class ViewSource(Protocol):
    """The part of the annotations repository a picture reads."""

    def get_view(self, dataset_id: str, view_id: str) -> Any: ...

    def list_marks(self, dataset_id: str) -> Sequence[Any]: ...


def is_saved_view_id(view: str | None) -> bool:
    """Whether ``view`` names a saved view (32 hex digits) rather than being a view state."""
    return view is not None and _SAVED_VIEW_ID.match(view.strip()) is not None


def resolve_view(source: ViewSource, dataset_id: str, view: str | None) -> tuple[str | None, list[dict[str, Any]]]:
    """The view state to render and the marks (contract Mark JSON) to draw over it.

    A view state (or None) is returned as it is, with no marks.

    Raises
    ------
    NotFound
        ``view`` is a saved-view id the dataset does not have.
    """
    if view is None or not is_saved_view_id(view):
        return view, []
    view_id = view.strip().lower()
    saved: _SavedView | None = source.get_view(dataset_id, view_id)
    if saved is None:
        raise NotFound(f"dataset {dataset_id} has no saved view {view_id}")
    marks: Sequence[_Record] = source.list_marks(dataset_id)
    if saved.marks is not None:
        wanted = set(saved.marks)
        marks = [m for m in marks if m.id in wanted]
    return saved.state, [m.to_dict() for m in marks]
