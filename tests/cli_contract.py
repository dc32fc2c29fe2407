"""The command line's bad-input contract, as test helpers: a failed command prints one line
``jaxcrash: error: …`` on stderr, nothing on stdout, exits 2, leaves no output (and no
temporary) behind and changes no input."""

from __future__ import annotations

import hashlib
from pathlib import Path

from jaxcrash.app.cli import main


def run(capsys, *argv) -> tuple[int, str, str]:
    """``jaxcrash ARGV`` in-process: (exit status, stdout, stderr)."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, out, err, *fragments) -> str:
    """Exit 2, empty stdout, one stderr line naming every fragment; returns that line."""
    assert status == 2, (status, err)
    assert out == "", out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxcrash: error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def snapshot(*roots: Path) -> dict[str, tuple[str, int]]:
    """Every file under ``roots`` (files or folders; symlinks not followed): its content hash
    and modification time, so a test can show nothing was modified."""
    state = {}
    for root in roots:
        paths = [root] if not root.is_dir() else sorted(root.rglob("*"))
        for path in paths:
            if path.is_symlink():
                state[str(path)] = ("link → " + str(path.readlink()), 0)
            elif path.is_file():
                state[str(path)] = (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns)
    return state


def temporaries(folder: Path) -> list[Path]:
    """Temporary files jaxcrash may have left under ``folder``."""
    return sorted(folder.rglob(".jaxcrash-*")) + sorted(folder.rglob("*.tmp"))
