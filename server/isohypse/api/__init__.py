"""The HTTP service: FastAPI app factory, thin routes, error table, uploads."""

from .app import create_app

__all__ = ["create_app"]
