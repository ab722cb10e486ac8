"""``firmware-py keys``: a key file made and rotated from the command line, the key
never printed."""

from __future__ import annotations

import os
import stat

from can_protocol.secoc import load_key_file
from firmware_py.cli import main


def test_generate_and_rotate(tmp_path, capsys) -> None:
    path = tmp_path / "bus.key"
    assert main(["keys", "generate", "--out", str(path), "--key-id", "3"]) == 0
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    ring = load_key_file(path)
    assert ring.current.key_id == 3
    assert main(["keys", "next", "--file", str(path)]) == 0
    assert main(["keys", "promote", "--file", str(path)]) == 0
    rotated = load_key_file(path)
    assert rotated.current.key_id == 4 and rotated.get(3).material() == ring.current.material()
    assert main(["keys", "retire", "--file", str(path)]) == 0
    assert sorted(load_key_file(path).keys) == [4]
    out = capsys.readouterr()
    for key in (ring.current.material(), rotated.current.material()):
        assert key.hex() not in out.out + out.err
    assert main(["keys", "generate", "--out", str(path)]) == 2
    assert "bus.key: exists" in capsys.readouterr().err
