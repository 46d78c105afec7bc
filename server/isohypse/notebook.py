"""``isohypse.show``: the viewer inline in a Jupyter notebook (an anywidget).

The widget's front end is ``web/src/widget.ts``: the browser viewer's own
:class:`Viewer` (same shaders, tiles, picking), built by ``npm run build``
into one ES module (``web/dist-widget/widget.js``, shipped in the wheel).
Its tiles come from a small HTTP server the kernel runs on 127.0.0.1: it
serves a tileset folder (or a surface built into a temporary folder), or
relays a running Isohypse service's dataset (a ``/view/<id>`` share link or
a ``tileset.json`` URL) with the dataset's key.

Parameters and camera are traits synchronised both ways: ``params`` and
``view`` (the page API's ``getParams()``/``getView()`` shapes), ``state``
(the view-state string), ``meta`` (the tileset's metadata once loaded),
``picked`` (the answer to :meth:`IsohypseWidget.pick`) and ``error``.
Needs the ``notebook`` extra (``anywidget``).
"""

from __future__ import annotations

import copy
import http.server
import os
import re
import tempfile
import threading
import urllib.error
import urllib.request
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

import anywidget
import traitlets

from .errors import InvalidParameter
from .resources import _ROOT

#: What a ``/view/<id>`` address of a service names.
_VIEW_URL = re.compile(r"^(?P<base>https?://[^/]+)(?P<prefix>/.*?)?/view/(?P<id>[^/]+)/?$")


def widget_module() -> Path:
    """The built widget module (``widget.js``): package data, else the checkout's ``web/dist-widget``."""
    packaged = resources.files("isohypse") / "_data" / "widget" / "widget.js"
    if packaged.is_file():
        return Path(str(packaged))  # wheels are installed unpacked
    built = _ROOT / "web" / "dist-widget" / "widget.js"
    if not built.is_file():
        raise InvalidParameter("the notebook widget is not built: run 'npm run build'")
    return built


class _Cors:
    """What both handlers send: any origin may read (the notebook's page is on another port)."""

    def cors(self: Any) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        self.send_header("Cache-Control", "no-cache")


class _FolderHandler(_Cors, http.server.SimpleHTTPRequestHandler):
    """Files of one folder by name, read-only (``translate_path`` keeps requests inside it)."""

    def end_headers(self) -> None:
        self.cors()
        super().end_headers()

    def list_directory(self, path: Any) -> None:
        self.send_error(404)  # files by name only, no folder listings
        return None

    def log_message(self, format: str, *args: Any) -> None:
        pass  # a notebook cell is no place for an access log


class _RelayHandler(_Cors, http.server.BaseHTTPRequestHandler):
    """GET relayed to a service's tileset folder, with the dataset's key (the service sends no CORS headers)."""

    server: _RelayServer

    def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
        path = urlsplit(self.path).path.lstrip("/")
        if not path or any(p in ("", ".", "..") for p in path.split("/")):
            self.send_error(404)
            return
        request = urllib.request.Request(self.server.upstream + path, headers=self.server.auth)
        try:
            with urllib.request.urlopen(request, timeout=60) as r:  # noqa: S310 (an http(s) URL checked by show)
                status, body, kind = r.status, r.read(), r.headers.get("Content-Type")
        except urllib.error.HTTPError as exc:
            status, body, kind = exc.code, b"", None
        except (urllib.error.URLError, OSError):
            status, body, kind = 502, b"", None
        self.send_response(status)
        self.cors()
        if kind:
            self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: Any) -> None:
        pass


class _RelayServer(http.server.ThreadingHTTPServer):
    upstream: str
    auth: dict[str, str]


class TileServer:
    """Serves a tileset on ``127.0.0.1`` from a daemon thread until :meth:`close`.

    Parameters
    ----------
    folder : Path, optional
        A tileset folder (with ``tileset.json``) to serve.
    upstream : str, optional
        Instead, the URL of a service's tileset folder (``.../tiles/<id>/``)
        to relay, sending ``key`` as ``Authorization: Bearer``.
    key : str, optional
    keep : TemporaryDirectory, optional
        Removed on :meth:`close` (a surface built for the widget).
    """

    def __init__(self, folder: Path | None = None, *, upstream: str | None = None, key: str | None = None,
                 keep: tempfile.TemporaryDirectory[str] | None = None) -> None:
        self._keep = keep
        self.httpd: http.server.ThreadingHTTPServer
        if upstream is not None:
            relay = _RelayServer(("127.0.0.1", 0), _RelayHandler)
            relay.upstream = upstream
            relay.auth = {"Authorization": f"Bearer {key}"} if key else {}
            self.httpd = relay
        elif folder is not None:
            root = str(Path(folder).resolve())
            self.httpd = http.server.ThreadingHTTPServer(
                ("127.0.0.1", 0), lambda *a: _FolderHandler(*a, directory=root))
        else:
            raise ValueError("TileServer needs a folder or an upstream URL")
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="isohypse-tiles", daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        """The ``tileset.json`` URL."""
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/tileset.json"

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        if self._keep is not None:
            self._keep.cleanup()
            self._keep = None


class IsohypseWidget(anywidget.AnyWidget):
    """The viewer in a notebook cell; traits mirror the page API (``docs/viewer.md``).

    Attributes
    ----------
    url : str
        The ``tileset.json`` the viewer loads.
    height : int
        Pixels of the cell's map.
    params, view : dict
        Every shading parameter and the camera, as ``getParams()`` and
        ``getView()`` give them; updated as the user pans, zooms or changes
        them, and applied when set from Python.
    state : str
        The view state (``docs/view-state.md``) of the picture: give it to
        :func:`isohypse.render` for the same picture on the server.
    meta : dict
        The tileset's ``asset.extras.isohypse`` once loaded (empty before).
    picked : dict
        The answer to the last :meth:`pick`: ``{"x", "y", "result"}``.
    error : str
        The viewer's last error message ("" when none).
    """

    _esm = traitlets.Unicode("").tag(sync=True)
    url = traitlets.Unicode("").tag(sync=True)
    height = traitlets.Int(480).tag(sync=True)
    params = traitlets.Dict().tag(sync=True)
    view = traitlets.Dict().tag(sync=True)
    state = traitlets.Unicode("").tag(sync=True)
    meta = traitlets.Dict().tag(sync=True)
    picked = traitlets.Dict().tag(sync=True)
    error = traitlets.Unicode("").tag(sync=True)

    def __init__(self, url: str, *, height: int = 480, server: TileServer | None = None, **kwargs: Any) -> None:
        super().__init__(_esm=widget_module().read_text("utf-8"), url=url, height=height, **kwargs)
        self._server = server

    # -- the page API --------------------------------------------------------

    def get_params(self) -> dict[str, Any]:
        """Every shading parameter (``getParams()``); empty until the tileset is loaded."""
        return copy.deepcopy(dict(self.params))

    def set_params(self, partial: dict[str, Any] | None = None, **kwargs: Any) -> None:
        """Merge a partial update (``setParams``): groups one level deep, ``tiers`` per index.

        Checked against ``shaders/params.json`` here when the current
        parameters are known, so a bad value raises
        :class:`~isohypse.shading.schema.ParamError` in the cell.
        """
        from .shading.params import merge_params
        from .shading.schema import validate_params
        from .shading.viewstate import REGISTRIES

        patch = {**(partial or {}), **kwargs}
        if self.params:
            merged = merge_params(dict(self.params), patch)
            validate_params(merged, REGISTRIES)
            self.params = merged
        else:
            self.params = patch

    def get_view(self) -> dict[str, Any]:
        """The camera (``getView()``): projection, target, distance, heading, tilt."""
        return copy.deepcopy(dict(self.view))

    def set_view(self, partial: dict[str, Any] | None = None, **kwargs: Any) -> None:
        """Move the camera (``setView``): the keys given replace the current ones."""
        self.view = {**dict(self.view), **(partial or {}), **kwargs}

    def pick(self, x: float, y: float) -> None:
        """Ask for the read-off at a canvas pixel (``pick(x, y)``).

        The answer arrives in :attr:`picked` (``{"x", "y", "result"}``,
        ``result`` as the page's ``pick`` gives it, or None off the surface)
        once the front end has drawn it. A running cell holds the kernel's
        messages back, so read it in a later cell, or observe the trait.
        """
        self.send({"kind": "pick", "x": float(x), "y": float(y)})

    def close(self) -> None:
        super().close()
        if self._server is not None:
            self._server.close()
            self._server = None


def service_tiles(url: str) -> tuple[str, str | None]:
    """The tileset folder URL and the key of a service's ``/view/<id>`` page (``#key=`` as a share link has it).

    A ``tileset.json`` URL is taken as it is (its folder, no key).
    """
    parts = urlsplit(url)
    m = _VIEW_URL.match(f"{parts.scheme}://{parts.netloc}{parts.path}")
    if m:
        key = None
        for part in parts.fragment.split("&"):
            if part.startswith("key="):
                key = unquote(part[4:])
        return f"{m['base']}{m['prefix'] or ''}/tiles/{m['id']}/", key
    if parts.path.endswith("/tileset.json"):
        return f"{parts.scheme}://{parts.netloc}{parts.path[: -len('tileset.json')]}", None
    raise InvalidParameter(f"{url[:200]!r} is neither a service's /view/<id> page nor a tileset.json URL")


def show(source: Any, *, height: int = 480, **params: Any) -> IsohypseWidget:
    """The viewer inline in a notebook: a surface, a built tileset or a running service's dataset.

    Parameters
    ----------
    source : Surface, str or PathLike
        A tileset folder (or its ``tileset.json``), any file
        :func:`isohypse.read` reads, a Surface (both built into a temporary
        folder that goes with the widget), or a URL: a service's
        ``/view/<id>`` page or any ``tileset.json`` (the service must allow
        the notebook's origin).
    height : int
        Pixels of the map.
    **params
        Initial shading parameters (``setParams``'s names, e.g. ``exaggeration=200``).

    Returns
    -------
    IsohypseWidget
        Display it (the last expression of a cell does).
    """
    from .public import build, tileset_folder

    if isinstance(source, str) and source.startswith(("http://", "https://")):
        upstream, key = service_tiles(source)
        server = TileServer(upstream=upstream, key=key)
        widget = IsohypseWidget(server.url, height=height, server=server)
    else:
        folder = tileset_folder(source) if isinstance(source, str | os.PathLike) else None
        keep = None
        if folder is None:
            keep = tempfile.TemporaryDirectory(prefix="isohypse-show-")
            folder = Path(keep.name) / "tileset"
            try:
                build(source, folder)
            except BaseException:
                keep.cleanup()
                raise
        server = TileServer(folder, keep=keep)
        widget = IsohypseWidget(server.url, height=height, server=server)
    if params:
        widget.params = params
    return widget
