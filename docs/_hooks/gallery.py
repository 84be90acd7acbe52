"""MkDocs hook: build the gallery's figures by running synth at documentation-build time.

Each entry of :data:`FIGURES` is one synth command line; its figure is written to a
temporary directory and added to the site as ``gallery/<name>.png``, so the pictures in
the documentation are always those the installed synth draws. ``docs/gallery.md``
shows them with the command that made each. A command that fails stops the build
(``mkdocs build --strict``) with its stderr.
"""

from __future__ import annotations

import logging
import os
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

_workdir: tempfile.TemporaryDirectory | None = None


def command_line(name: str, out: str) -> list[str]:
    """The synth command line of figure ``name`` writing to ``out``."""
    return ["synth", *(out if arg == "{out}" else arg for arg in FIGURES[name])]


def _run(name: str, out: Path) -> None:
    argv = [a for a in command_line(name, str(out))[1:]]
    code = "import sys; from synth.cli import main; sys.exit(main(sys.argv[1:]))"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True,
                          text=True, env=env, timeout=120, check=False)
    if done.returncode not in (0, 1) or not out.exists():  # 1: a check fails, still drawn
        raise RuntimeError(f"gallery figure {name!r} failed (exit {done.returncode}):\n"
                           f"{done.stderr.strip()}")


def on_files(files, config):
    """Draw every figure and add it to the site as ``gallery/<name>.png``."""
    global _workdir
    _workdir = tempfile.TemporaryDirectory(prefix="synth-gallery-")
    root = Path(_workdir.name)
    for name in FIGURES:
        out = root / "gallery" / f"{name}.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        _run(name, out)
        files.append(File(f"gallery/{name}.png", src_dir=str(root),
                          dest_dir=config["site_dir"],
                          use_directory_urls=config["use_directory_urls"]))
    log.info("gallery: %d figures drawn", len(FIGURES))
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
