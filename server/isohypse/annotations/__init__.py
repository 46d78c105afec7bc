"""Marks on a surface: the shared facts, request models, GeoJSON, heights and live changes.

The repository of marks, replies, saved views and the change log is
:mod:`isohypse.store.annotations`; the HTTP routes are in
``api/routes/annotations.py``, ``views.py`` and ``changes.py``.
"""
