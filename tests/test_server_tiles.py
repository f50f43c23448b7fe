"""The tile proxy: fetched once from the upstream, served from the cache ever after."""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from tests.support.server import LiveServer, server_config

PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 64  # enough of a PNG for a cache


class Upstream:
    """A tile server on loopback that counts its requests."""

    def __init__(self) -> None:
        self.requests: list[str] = []
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                owner.requests.append(self.path)
                if self.path.startswith("/missing/"):
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "image/png")
                self.send_header("Content-Length", str(len(PNG)))
                self.end_headers()
                self.wfile.write(PNG)

            def log_message(self, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}"

    def __enter__(self) -> Upstream:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def test_tiles_are_cached_and_served_offline(tmp_path: Path) -> None:
    with Upstream() as upstream:
        config = server_config(tmp_path / "data", tile_url=upstream.url + "/{z}/{x}/{y}.png")
        with LiveServer(config) as live, live.client() as http:
            info = http.get("/api/server").json()
            assert info["tiles"]["url"] == "/tiles/{z}/{x}/{y}.png"
            first = http.get("/tiles/15/9650/12340.png")
            assert first.status_code == 200 and first.content == PNG
            again = http.get("/tiles/15/9650/12340.png")
            assert again.content == PNG
            assert upstream.requests == ["/15/9650/12340.png"]  # fetched once
            assert http.get("/tiles/3/99/0.png").status_code == 404  # not a tile
    # Offline: the upstream is gone, the server restarts on the same data directory.
    config = server_config(tmp_path / "data", tile_url="http://127.0.0.1:9/{z}/{x}/{y}.png")
    with LiveServer(config) as live, live.client() as http:
        assert http.get("/tiles/15/9650/12340.png").content == PNG
        missing = http.get("/tiles/15/9651/12340.png")
        assert missing.status_code == 404  # unreachable upstream: no tile, no 500
    # No upstream at all: what was seen is still there, and advertised.
    with LiveServer(server_config(tmp_path / "data")) as live, live.client() as http:
        assert http.get("/api/server").json()["tiles"] is not None
        assert http.get("/tiles/15/9650/12340.png").status_code == 200


def test_no_tiles_without_upstream_or_cache(tmp_path: Path) -> None:
    with LiveServer(server_config(tmp_path)) as live, live.client() as http:
        assert http.get("/api/server").json()["tiles"] is None
        assert http.get("/tiles/1/0/0.png").status_code == 404


@pytest.mark.parametrize("url", ["ftp://x/{z}/{x}/{y}", "https://tiles.example/{z}/{x}.png"])
def test_gcs_serve_refuses_a_bad_tile_url(url: str, capsys: pytest.CaptureFixture[str]) -> None:
    from gcs.cli import main

    assert main(["serve", "--tiles", url, "--port", "8999"]) == 2
    assert "--tiles" in capsys.readouterr().err
