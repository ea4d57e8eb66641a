"""Fetch the dashboard's icon font so the Voila page needs nothing from outside.

Voila's ``lab`` template links Font Awesome 5 from a CDN.  The dashboard's template
(``app/voila/share/voila/templates/mps``) links a local copy instead, which this command
puts in place from the npm package ``@fortawesome/fontawesome-free`` (pinned, checked
against its SHA-256)::

    python -m app.setup_assets            # npm pack + unpack (about 2 s); no-op if present
    python -m app.setup_assets --force    # fetch again
    python -m app.setup_assets --tarball fontawesome-free-5.15.4.tgz   # offline, from a file

The files go to a git-ignored folder; `python -m app.serve` runs this when they are missing.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

PACKAGE = "@fortawesome/fontawesome-free"
VERSION = "5.15.4"        # the version Voila 0.5 itself bundles
SHA256 = "6d890608585d48f50f6434a90ed3f581e76d360edb26800dba2f782ef3e77e11"

HERE = Path(__file__).resolve().parent
#: the folder given to Jupyter (JUPYTER_PATH) so that Voila finds the "mps" template
JUPYTER_DATA = HERE / "voila" / "share"
TEMPLATE = "mps"
TEMPLATE_DIR = JUPYTER_DATA / "voila" / "templates" / TEMPLATE
TARGET = TEMPLATE_DIR / "static" / "fontawesome"
#: what the template links (css) and what that css loads (webfonts)
NEEDED = ("css/all.min.css", "css/v4-shims.min.css", "webfonts/fa-solid-900.woff2",
          "webfonts/fa-regular-400.woff2", "webfonts/fa-brands-400.woff2")


def assets_ready(target: Path = TARGET) -> bool:
    return all((target / f).is_file() for f in NEEDED)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _npm_pack(folder: Path) -> Path:
    npm = shutil.which("npm")
    if npm is None:
        raise RuntimeError("npm is not installed: install Node.js/npm, or pass --tarball "
                           f"with {PACKAGE}-{VERSION}.tgz fetched elsewhere")
    out = subprocess.run([npm, "pack", f"{PACKAGE}@{VERSION}", "--silent"], cwd=folder,
                         capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        raise RuntimeError(f"npm pack {PACKAGE}@{VERSION} failed:\n{out.stderr.strip()}")
    tgz = sorted(folder.glob("*.tgz"))
    if not tgz:
        raise RuntimeError(f"npm pack {PACKAGE}@{VERSION} produced no tarball")
    return tgz[0]


def install(tarball: Path | None = None, target: Path = TARGET, force: bool = False) -> Path:
    """Put css/ and webfonts/ of Font Awesome into ``target``; returns ``target``."""
    if assets_ready(target) and not force:
        return target
    with tempfile.TemporaryDirectory(prefix="mps-fa-") as tmp:
        tmp = Path(tmp)
        tgz = Path(tarball) if tarball else _npm_pack(tmp)
        digest = _sha256(tgz)
        if digest != SHA256:
            raise RuntimeError(f"{tgz.name} has SHA-256 {digest}, expected {SHA256} "
                               f"({PACKAGE}@{VERSION}); refusing to install it")
        unpack = tmp / "unpacked"
        with tarfile.open(tgz) as tf:
            members = [m for m in tf.getmembers() if m.isfile() and
                       m.name.startswith(("package/css/", "package/webfonts/",
                                          "package/LICENSE.txt"))]
            tf.extractall(unpack, members=members, filter="data")
        staging = target.with_name(target.name + ".new")
        shutil.rmtree(staging, ignore_errors=True)
        shutil.copytree(unpack / "package", staging)
        shutil.rmtree(target, ignore_errors=True)
        os.replace(staging, target)
    if not assets_ready(target):
        raise RuntimeError(f"{target} is missing some of {', '.join(NEEDED)} after unpacking")
    return target


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.setup_assets", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--force", action="store_true", help="fetch again even if present")
    ap.add_argument("--tarball", type=Path, default=None,
                    help=f"use this {PACKAGE}-{VERSION}.tgz instead of running npm pack")
    args = ap.parse_args(argv)
    try:
        path = install(args.tarball, force=args.force)
    except RuntimeError as e:
        print(f"setup_assets: {e}", file=sys.stderr)
        return 1
    print(f"Font Awesome {VERSION} ready in {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
