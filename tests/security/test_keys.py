"""Key files: written for the owner only, refused when missing, unreadable, open to
others or malformed (the error names the file), rotation, and key bytes never shown."""

from __future__ import annotations

import logging
import os
import pickle
import stat
from pathlib import Path

import pytest

from can_protocol.secoc import KeyFileError, MacEngine, generate_key_file, load_key_file
from can_protocol.secoc.keys import add_next_key, promote_next_key, retire_old_keys


def test_generated_file_is_owner_only_and_loads(tmp_path: Path) -> None:
    path = tmp_path / "bus.key"
    ring = generate_key_file(path)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    again = load_key_file(path)
    assert again.current.key_id == ring.current.key_id == 1
    assert again.current.material() == ring.current.material()
    assert len(ring.current.material()) == 16
    assert generate_key_file(tmp_path / "b.key").current.material() != ring.current.material()


def test_generate_refuses_to_overwrite_and_missing_folders(tmp_path: Path) -> None:
    path = tmp_path / "bus.key"
    generate_key_file(path)
    before = path.read_bytes()
    with pytest.raises(KeyFileError, match="bus.key: exists"):
        generate_key_file(path)
    assert path.read_bytes() == before
    with pytest.raises(KeyFileError, match="nodir"):
        generate_key_file(tmp_path / "nodir" / "x.key")


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o660, 0o644, 0o700 | 0o004])
def test_a_file_open_to_group_or_others_is_refused(tmp_path: Path, mode: int) -> None:
    path = tmp_path / "bus.key"
    generate_key_file(path)
    os.chmod(path, mode)
    with pytest.raises(KeyFileError, match=r"bus.key: .*group or others.*chmod 600"):
        load_key_file(path)


def test_missing_unreadable_and_wrong_files_name_the_file(tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(KeyFileError, match="none.key: key file missing"):
        load_key_file(tmp_path / "none.key")
    with pytest.raises(KeyFileError, match="not a regular file"):
        load_key_file(tmp_path)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(KeyFileError, match="cannot be read"):
        load_key_file(tmp_path / "afile" / "bus.key")       # ENOTDIR
    path = tmp_path / "bus.key"
    generate_key_file(path)

    def denied(*_a, **_k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "read_text", denied)
    with pytest.raises(KeyFileError, match="bus.key: key file cannot be read"):
        load_key_file(path)


@pytest.mark.parametrize(("content", "why"), [
    ("not json", "not JSON"),
    ('{"format": "other"}', "format"),
    ('{"format": "sphere-secoc-keys/1", "current": 1, "keys": {}}', "no keys"),
    ('{"format": "sphere-secoc-keys/1", "current": 1, "keys": {"1": "abcd"}}', "hex digits"),
    ('{"format": "sphere-secoc-keys/1", "current": 1, "keys": {"99": "' + "00" * 16 + '"}}',
     "key id"),
    ('{"format": "sphere-secoc-keys/1", "current": 2, "keys": {"1": "' + "00" * 16 + '"}}',
     "current"),
])
def test_malformed_files_are_refused(tmp_path: Path, content: str, why: str) -> None:
    path = tmp_path / "bus.key"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o600)
    os.write(fd, content.encode())
    os.close(fd)
    with pytest.raises(KeyFileError, match=why) as info:
        load_key_file(path)
    assert "bus.key" in str(info.value)


def test_rotation_keeps_both_keys_until_retired(tmp_path: Path) -> None:
    path = tmp_path / "bus.key"
    first = generate_key_file(path).current
    ring = add_next_key(path)
    assert sorted(ring.keys) == [1, 2] and ring.current.key_id == 1
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    ring = promote_next_key(path)
    assert ring.current.key_id == 2 and ring.get(1).material() == first.material()
    ring = retire_old_keys(path)
    assert sorted(ring.keys) == [2] and load_key_file(path).current.key_id == 2


def test_no_key_material_in_repr_str_errors_pickles_or_logs(tmp_path: Path, caplog) -> None:
    path = tmp_path / "bus.key"
    ring = generate_key_file(path)
    key = ring.current
    secret_hex = key.material().hex()
    shown = [repr(key), str(key), repr(ring), str(ring), repr(MacEngine(key)),
             f"{key}", f"{ring!r}"]
    with caplog.at_level(logging.DEBUG):
        logging.getLogger("sphere.test").warning("key %s ring %r", key, ring)
    shown.append(caplog.text)
    with pytest.raises(TypeError) as pickled:
        pickle.dumps(key)
    shown.append(str(pickled.value))
    os.chmod(path, 0o644)
    with pytest.raises(KeyFileError) as exposed:
        load_key_file(path)
    shown.append(str(exposed.value))
    os.chmod(path, 0o600)
    broken = path.read_text().replace(secret_hex, secret_hex[:-1] + "z")
    path.write_text(broken)
    with pytest.raises(KeyFileError) as malformed:
        load_key_file(path)
    shown += [str(malformed.value), repr(malformed.value.__context__)]
    for text in shown:
        for fragment in (secret_hex, secret_hex[:8], secret_hex[-8:],
                         repr(key.material())[2:10]):
            assert fragment not in text, text
