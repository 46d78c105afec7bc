"""Settings: environment variables, flags on top, one-line errors; the serve command's flags."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from isohypse.cli import cli
from isohypse.errors import InvalidParameter
from isohypse.settings import load_settings


def test_environment_then_flags(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ISOHYPSE_PORT", "9123")
    monkeypatch.setenv("ISOHYPSE_DATA_DIR", str(tmp_path / "env"))
    monkeypatch.setenv("ISOHYPSE_MAX_UPLOAD_MB", "7")
    monkeypatch.setenv("ISOHYPSE_DEMO", "false")
    s = load_settings()
    assert (s.port, s.data_dir, s.max_upload_bytes, s.demo) == (
        9123, (tmp_path / "env").resolve(), 7 * 1024 * 1024, False)
    assert s.resolved_database_url == f"sqlite:///{(tmp_path / 'env').resolve()}/isohypse.db"
    s = load_settings(port=9200, data_dir=tmp_path / "flag", workers=None)  # None: flag not given
    assert (s.port, s.data_dir, s.workers) == (9200, (tmp_path / "flag").resolve(), 1)
    monkeypatch.setenv("ISOHYPSE_DATABASE_URL", "postgresql+psycopg://u:p@db/isohypse")
    assert load_settings().resolved_database_url == "postgresql+psycopg://u:p@db/isohypse"


@pytest.mark.parametrize(("kw", "words"), [({"port": 70000}, "port"), ({"workers": 0}, "workers"),
                                           ({"max_upload_mb": 0}, "max_upload_mb")])
def test_invalid_settings_are_one_line(kw: dict, words: str) -> None:
    with pytest.raises(InvalidParameter, match=words) as info:
        load_settings(**kw)
    assert "\n" not in str(info.value)


def test_serve_help_lists_every_flag() -> None:
    out = CliRunner().invoke(cli, ["serve", "--help"]).output
    for flag in ("--host", "--port", "--data-dir", "--database-url", "--max-upload-mb",
                 "--workers", "--no-demo"):
        assert flag in out, flag
