"""scripts/apt_sources.sh: the backports entry of scripts/setup.sh comes from the machine's own
bookworm mirror (one-line sources.list / *.list, or deb822 *.sources), never a fixed address.

The sample hosts are reserved names (``.example``, ``.invalid``): nothing here is a real mirror.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HELPER = REPO / "scripts" / "apt_sources.sh"


def _run(function: str, apt_dir: Path) -> subprocess.CompletedProcess:
    # under setup.sh's own shell options, so that a failing test inside the helper would abort here too
    script = f'set -euo pipefail; . "{HELPER}"; {function} "{apt_dir}"'
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=30)


def _apt(tmp_path: Path, files: dict[str, str]) -> Path:
    apt = tmp_path / "apt"
    (apt / "sources.list.d").mkdir(parents=True)
    for name, text in files.items():
        (apt / name).write_text(text)
    return apt


DEB822 = """\
# a comment
Types: deb-src
URIs: http://src.mirror.example/debian
Suites: bookworm
Components: main

Types: deb
URIs: http://security.mirror.example/debian-security
Suites: bookworm-security
Components: main

Types: deb
URIs: http://off.mirror.example/debian
Suites: bookworm
Components: main
Enabled: no

Types: deb
URIs: http://mirror.example/debian http://second.mirror.example/debian
Suites: bookworm bookworm-updates
Components: main contrib
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
"""


@pytest.mark.parametrize("files, expected", [
    ({"sources.list": "# deb http://commented.mirror.example/debian bookworm main\n"
                      "deb-src http://src.mirror.example/debian bookworm main\n"
                      "deb http://security.mirror.example/debian-security bookworm-security main\n"
                      "deb http://mirror.example/debian bookworm main contrib\n"},
     "http://mirror.example/debian"),
    ({"sources.list": "deb [arch=amd64 signed-by=/usr/share/keyrings/k.gpg] https://mirror.example/debian/ bookworm main\n"},
     "https://mirror.example/debian/"),
    ({"sources.list": "deb http://other.mirror.example/debian bookworm contrib\n",
      "sources.list.d/local.list": "deb http://proxy.invalid:3142/debian bookworm main  # proxied\n"},
     "http://proxy.invalid:3142/debian"),
    ({"sources.list.d/debian.sources": DEB822}, "http://mirror.example/debian"),
    # an empty sources.list beside a deb822 file (Debian 12's container images)
    ({"sources.list": "", "sources.list.d/debian.sources": DEB822}, "http://mirror.example/debian"),
])
def test_mirror_is_read_from_the_machines_bookworm_main_entry(tmp_path, files, expected):
    r = _run("debian_mirror", _apt(tmp_path, files))
    assert r.returncode == 0, r.stderr
    assert r.stdout == expected + "\n"


@pytest.mark.parametrize("files", [
    {},
    {"sources.list": "deb http://mirror.example/debian bullseye main\n"},
    {"sources.list": "deb cdrom:[Debian 12]/ bookworm main\n"},
    {"sources.list.d/debian.sources": "Types: deb\nURIs: http://mirror.example/debian\nSuites: bookworm\n"
                                      "Components: main\nEnabled: no\n"},
])
def test_no_bookworm_main_entry_prints_nothing_and_fails(tmp_path, files):
    r = _run("debian_mirror", _apt(tmp_path, files))
    assert r.returncode == 1 and r.stdout == ""


@pytest.mark.parametrize("files, present", [
    ({"sources.list": "deb http://mirror.example/debian bookworm main\n"}, False),
    ({"sources.list": "deb http://mirror.example/debian bookworm-backports main\n"}, True),
    ({"sources.list.d/backports.sources": "Types: deb\nURIs: http://mirror.example/debian\n"
                                          "Suites: bookworm-backports\nComponents: main\n"}, True),
    ({"sources.list.d/bookworm-backports.list": ""}, True),
])
def test_has_backports(tmp_path, files, present):
    assert (_run("has_backports", _apt(tmp_path, files)).returncode == 0) == present


def test_setup_writes_no_fixed_mirror_address():
    """setup.sh takes the address from the machine; no Debian host is written into the repository's scripts."""
    text = (REPO / "scripts" / "setup.sh").read_text()
    assert "debian_mirror" in text and "bookworm-backports main" in text
    for path in (p for p in (REPO / "scripts").iterdir() if p.is_file()):
        assert not re.search(r"deb\s+https?://", path.read_text()), f"{path.name} writes a fixed apt entry"
