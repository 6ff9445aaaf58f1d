"""orchestrator.files, the one bounded reader of the files a user names: a regular file only
(no FIFO, device or folder, never waited on), at most its limit (exactly), text that must
decode, and sizes printed as people read them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from orchestrator.files import (
    FileRefusedError,
    NotTomlError,
    format_size,
    open_regular,
    read_regular_file,
    read_text_file,
    read_toml_file,
)


@pytest.mark.parametrize(
    "n,text",
    [
        (0, "0 bytes"),
        (1, "1 byte"),
        (512, "512 bytes"),
        (1023, "1023 bytes"),
        (4 << 10, "4 KiB"),
        (1536, "1.5 KiB"),
        (2**20, "1 MiB"),
        (16 << 20, "16 MiB"),
        (512 << 20, "512 MiB"),
        (1000 << 20, "1000 MiB"),
        (3 << 30, "3 GiB"),
    ],
)
def test_format_size(n, text):
    assert format_size(n) == text


def refusal(path: Path, limit: int = 1 << 20) -> FileRefusedError:
    with pytest.raises(FileRefusedError) as err:
        read_regular_file(path, limit)
    assert "\n" not in str(err.value) and str(path) not in str(err.value)
    return err.value


def test_what_is_not_a_regular_file_is_refused_without_waiting(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "zero").symlink_to("/dev/zero")
    (tmp_path / "dir").mkdir()
    (tmp_path / "dangling").symlink_to(tmp_path / "gone")
    for name in ("fifo", "zero"):
        err = refusal(tmp_path / name)
        assert (err.reason, str(err)) == (
            "not_regular",
            "not a regular file (a FIFO, socket or device is not read)",
        )
    assert (refusal(tmp_path / "dir").reason, str(refusal(tmp_path / "dir"))) == (
        "not_regular",
        "is a folder, not a file",
    )
    for name in ("none", "dangling"):
        err = refusal(tmp_path / name)
        assert err.missing and str(err) == "file not found"
    assert refusal(Path("a\0b")).reason == "unreadable"


def test_the_size_cap_is_exact_and_read_unread(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"x" * 4096)
    assert read_regular_file(path, 4096) == b"x" * 4096
    err = refusal(path, 4095)
    assert (err.reason, str(err)) == ("too_large", "larger than the 4 KiB allowed")
    with open(tmp_path / "sparse", "wb") as f:  # 64 GiB, nothing on disk: refused by size
        f.truncate(64 << 30)
    assert str(refusal(tmp_path / "sparse", 1 << 20)) == "larger than the 1 MiB allowed"
    with pytest.raises(FileRefusedError):
        os.close(open_regular(tmp_path / "sparse", 1 << 20))
    os.close(open_regular(path, 4096))


def test_text_must_decode(tmp_path):
    path = tmp_path / "t"
    path.write_bytes(b"a = 1\r\nb = 2\r\n")
    assert read_text_file(path, 100) == "a = 1\nb = 2\n"
    assert read_toml_file(path, 100) == {"a": 1, "b": 2}
    path.write_bytes(b"a = '\xff'\n")
    with pytest.raises(FileRefusedError) as err:
        read_text_file(path, 100)
    assert (err.value.reason, str(err.value)) == (
        "not_text",
        "not UTF-8 text (invalid start byte at byte 5)",
    )
    with pytest.raises(NotTomlError, match=r"^not UTF-8 text \(invalid start byte at byte 5\)$"):
        read_toml_file(path, 100)


def test_toml_problems_are_one_line(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("a = " + "[" * 100_000)
    with pytest.raises(NotTomlError) as err:
        read_toml_file(path, 1 << 20)
    assert str(err.value) == "nested too deeply"
    path.write_text("a = \n")
    with pytest.raises(NotTomlError) as err:
        read_toml_file(path, 100)
    assert "\n" not in str(err.value)
