"""``bundleimpact study``: usage errors and system refusals in one line, like every other subcommand."""

from __future__ import annotations

import errno

import pytest

pytest.importorskip("zarr", reason="study stores need the 'study' extra (zarr)")

from bundleimpact.cli import main  # noqa: E402
from bundleimpact.studies import run as study_run  # noqa: E402


@pytest.mark.parametrize("argv", [["study"], ["study", "solo12_drop", "--bogus"], ["study", "solo12_drop",
                                                                                   "--workers", "two"]])
def test_usage_errors_are_one_line(capsys, argv):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact study: error: ") and err.count("\n") == 1, err


def test_a_full_disk_is_one_line_naming_the_store(capsys, monkeypatch, tmp_path):
    def full(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "s.zarr"))

    monkeypatch.setattr(study_run, "run_study", full)
    assert main(["study", "solo12_drop", "--store", str(tmp_path / "s.zarr"), "--scheduler", "serial"]) == 1
    err = capsys.readouterr().err
    assert err == f"bundleimpact: error: No space left on device: {tmp_path / 's.zarr'}\n"


def test_a_bad_worker_count_names_the_option(capsys, tmp_path):
    assert main(["study", "solo12_drop", "--store", str(tmp_path / "w.zarr"), "--workers", "0"]) == 1
    assert capsys.readouterr().err == "bundleimpact: error: --workers must be an integer >= 1, got 0\n"
