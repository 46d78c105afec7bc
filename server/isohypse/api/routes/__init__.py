"""Thin routes; each module has a ``router`` listed in :data:`isohypse.api.app.ROUTERS`."""
