"""Fails when a locked dependency needs a newer Rust than the workspace's `rust-version`.

Clippy's `incompatible_msrv` lint checks our own use of the standard library against
`rust-version`; this checks what the lock file pins, which clippy does not see.
"""
import json
import subprocess
import sys


def version(text):
    return tuple(int(part) for part in text.split("."))


metadata = json.loads(
    subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--locked"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
ours = {p["id"] for p in metadata["packages"] if p["source"] is None}
stated = {version(p["rust_version"]) for p in metadata["packages"] if p["id"] in ours}
if len(stated) != 1:
    sys.exit(f"workspace crates state different rust-version values: {sorted(stated)}")
msrv = stated.pop()
too_new = sorted(
    (version(p["rust_version"]), p["name"], p["version"])
    for p in metadata["packages"]
    if p["id"] not in ours and p.get("rust_version") and version(p["rust_version"]) > msrv
)
if too_new:
    needed = ".".join(map(str, too_new[-1][0]))
    names = ", ".join(f"{n} {v}" for _, n, v in too_new)
    sys.exit(f"rust-version {'.'.join(map(str, msrv))} is stated, but {names} need up to {needed}")
print(f"rust-version {'.'.join(map(str, msrv))}: every locked dependency builds with it")
