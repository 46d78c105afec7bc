"""A small static server for the built web app and test tilesets.

The service engineer's FastAPI app mounts the same routes in production; the
browser tests and ``bench/bench_viewer.py`` only need the static part:
``/view/<id>`` is the viewer page, ``/tiles/<id>/...`` a tileset folder, and
everything else a file of ``web/dist``.
"""

from __future__ import annotations

import mimetypes
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

from isohypse.api.guard import SECURITY_HEADERS

mimetypes.add_type("model/gltf-binary", ".glb")
mimetypes.add_type("application/json", ".json")
mimetypes.add_type("text/javascript", ".js")
mimetypes.add_type("application/wasm", ".wasm")


class _Handler(SimpleHTTPRequestHandler):
    """Maps the three route families onto two folders, nothing outside them."""

    def __init__(self, *args, dist: Path, tiles: Path, **kwargs):
        self._dist = dist
        self._tiles = tiles
        super().__init__(*args, directory=str(dist), **kwargs)

    def translate_path(self, path: str) -> str:
        parts = [p for p in unquote(urlsplit(path).path).split("/") if p]
        if any(p in ("..", ".") or "\\" in p for p in parts):
            return str(self._dist / "__forbidden__")
        if parts[:1] == ["view"]:
            return str(self._dist / "view.html")
        if parts[:1] == ["tiles"] and len(parts) >= 3:
            return str(self._tiles.joinpath(*parts[1:]))
        if not parts:
            return str(self._dist / "index.html")
        return str(self._dist.joinpath(*parts))

    def end_headers(self) -> None:
        # Tests rebuild tilesets under the same names: never let the browser reuse one.
        self.send_header("Cache-Control", "no-store")
        # The service's Content-Security-Policy and friends, so that every viewer
        # test also proves the pages work under them (a violation is a console error).
        for name, value in SECURITY_HEADERS:
            self.send_header(name.decode(), value.decode())
        super().end_headers()

    def log_message(self, format: str, *args) -> None:  # noqa: A002 - stdlib signature
        pass


class StaticServer:
    """Serve ``dist`` and ``tiles`` on 127.0.0.1 in a background thread.

    Parameters
    ----------
    dist : Path
        The built web app (``web/dist``).
    tiles : Path
        Folder holding one tileset folder per dataset id.
    port : int
        0 picks a free port.
    """

    def __init__(self, dist: Path, tiles: Path, port: int = 0):
        handler = partial(_Handler, dist=Path(dist), tiles=Path(tiles))
        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}"

    def __enter__(self) -> StaticServer:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
