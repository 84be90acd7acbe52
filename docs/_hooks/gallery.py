"""MkDocs hook: build the gallery's figures by running synth at documentation-build time.

Each entry of :data:`FIGURES` is one synth command line; its figure is written to a
temporary directory and added to the site as ``gallery/<name>.png``, so the pictures in
the documentation are always those the installed synth draws. ``docs/gallery.md``
shows them with the command that made each. A command that fails stops the build
(``mkdocs build --strict``) with its stderr.

A figure is cached under ``.cache/docs-gallery/`` by a hash of its command line and of
synth's source and bundled problems, so ``mkdocs serve`` redraws only after synth changes.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.hooks.gallery")

# name -> synth arguments; "{out}" is the figure's path. Each runs in about a second.
FIGURES: dict[str, list[str]] = {
    "bode-table1": ["plot", "bode", "--delay", "0.1ms", "--out", "{out}"],
    "nyquist-table1": ["plot", "nyquist", "--delay", "0.1ms", "--out", "{out}"],
    "bode-uncertain": ["plot", "bode", "--delay", "0.1ms", "--uncertain", "Jj=±20%",
                       "--out", "{out}"],
    "contact-map": ["contact", "--delay", "0.1ms", "--out", "{out}"],
    "simulate-weight": ["simulate", "--delay", "0.1ms", "--scenario", "weight",
                        "--plot", "{out}"],
}

ROOT = Path(__file__).resolve().parents[2]
CACHE = ROOT / ".cache" / "docs-gallery"

_workdir: tempfile.TemporaryDirectory | None = None


def _source_hash() -> str:
    """SHA-256 of synth's sources and bundled problems (what a figure depends on)."""
    digest = hashlib.sha256()
    for path in sorted([*(ROOT / "synth").rglob("*.py"), *(ROOT / "problems").glob("*.toml")]):
        digest.update(path.relative_to(ROOT).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def command_line(name: str, out: str) -> list[str]:
    """The synth command line of figure ``name`` writing to ``out``."""
    return ["synth", *(out if arg == "{out}" else arg for arg in FIGURES[name])]


def _start(name: str, out: Path) -> subprocess.Popen:
    """Start drawing figure ``name`` into ``out`` (the figures are drawn in parallel)."""
    argv = command_line(name, str(out))[1:]
    code = "import sys; from synth.cli import main; sys.exit(main(sys.argv[1:]))"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-c", code, *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=env)


def _finish(name: str, out: Path, process: subprocess.Popen) -> None:
    _, stderr = process.communicate(timeout=300)
    if process.returncode not in (0, 1) or not out.exists():  # 1: a check fails, still drawn
        raise RuntimeError(f"gallery figure {name!r} failed (exit {process.returncode}):\n"
                           f"{stderr.strip()}")


def on_files(files, config):
    """Draw every figure and add it to the site as ``gallery/<name>.png``."""
    global _workdir
    _workdir = tempfile.TemporaryDirectory(prefix="synth-gallery-")
    root = Path(_workdir.name)
    source = _source_hash()
    running = {}
    for name in FIGURES:
        out = root / "gallery" / f"{name}.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        key = hashlib.sha256((source + repr(FIGURES[name])).encode()).hexdigest()[:16]
        cached = CACHE / f"{name}-{key}.png"
        if cached.exists():
            shutil.copyfile(cached, out)
        else:
            running[name] = (out, cached, _start(name, out))
        files.append(File(f"gallery/{name}.png", src_dir=str(root),
                          dest_dir=config["site_dir"],
                          use_directory_urls=config["use_directory_urls"]))
    try:
        for name, (out, cached, process) in running.items():
            _finish(name, out, process)
            CACHE.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(out, cached)
    finally:  # a failed figure stops the build: end the ones still drawing
        for _, _, process in running.values():
            if process.poll() is None:
                process.kill()
                process.wait()
    drawn = len(running)
    log.info("gallery: %d figures, %d drawn, %d from the cache", len(FIGURES), drawn,
             len(FIGURES) - drawn)
    return files


def on_page_markdown(markdown, page, config, files):
    """Replace ``{{ gallery-command NAME }}`` by the command that draws figure NAME."""
    for name in FIGURES:
        shown = " ".join(command_line(name, f"{name}.png"))
        markdown = markdown.replace(f"{{{{ gallery-command {name} }}}}", shown)
    return markdown


def on_post_build(config):
    if _workdir is not None:
        _workdir.cleanup()
