"""The systemd unit gives the kernel cache a place that is writable under
``ProtectSystem=strict`` and points the controller at it."""

from __future__ import annotations

from pathlib import Path

UNIT = Path(__file__).resolve().parents[2] / "deploy" / "firmware-py.service"


def _service() -> dict[str, list[str]]:
    keys: dict[str, list[str]] = {}
    section = None
    for line in UNIT.read_text().splitlines():
        line = line.strip()
        if line.startswith("["):
            section = line
        elif section == "[Service]" and "=" in line and not line.startswith("#"):
            key, value = line.split("=", 1)
            keys.setdefault(key, []).append(value)
    return keys


def test_the_kernel_cache_lives_in_the_units_cache_directory() -> None:
    service = _service()
    assert service["ProtectSystem"] == ["strict"]
    # CacheDirectory=NAME is /var/cache/NAME, created writable for User= by systemd
    (name,) = service["CacheDirectory"]
    env = dict(v.split("=", 1) for v in service["Environment"])
    assert Path(env["FIRMWARE_PY_CACHE_DIR"]).is_relative_to(Path("/var/cache") / name)
