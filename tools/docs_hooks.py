"""MkDocs hooks of the documentation site (``make docs``).

- Before the build, the figures the guides show are generated into
  ``docs/figures/`` by the same commands a user runs. Each command's output is
  kept with the SHA-256 of what made it (the package's sources and presets, the
  script it runs, its arguments); it is made again only when that changes, so a
  build never shows stale figures and an unchanged tree is not simulated twice.
- The home page is the README, its ``docs/`` links made relative to the
  site, followed by the reproduced Fig. 5 (the README shows Fig. 4).
"""

from __future__ import annotations

import hashlib
import logging
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"
STAMPS = FIGURES / ".inputs"
SOURCES = ROOT / "src" / "flexjoint"
COMMANDS = (
    ("reproduce", ["-m", "flexjoint.cli", "reproduce", "--out", "reproduce"]),
    ("analysis", ["-m", "flexjoint.cli", "analyze", "paper-position", "--out", "analysis"]),
    ("digital", [str(ROOT / "examples" / "digital_study.py"), "--out", "digital"]),
    ("estimation", [str(ROOT / "examples" / "estimation_study.py"), "--out", "estimation"]),
    ("architecture", [str(ROOT / "tools" / "layers_figure.py"), "architecture/layers.png"]),
    ("multilink position",
     ["-m", "flexjoint.cli", "simulate", "two-link-position", "--out", "multilink/position"]),
    ("multilink tracking",
     ["-m", "flexjoint.cli", "simulate", "two-link-tracking", "--out", "multilink/tracking"]),
    ("multilink compare",
     ["-m", "flexjoint.cli", "compare", "two-link-tracking", "--controllers",
      "eid,eid-no-estimate,fl,pd,smc", "--out", "multilink/compare"]),
    ("excite",
     ["-m", "flexjoint.cli", "excite", "position-4096", "--out", "excite"]),
    ("identification",
     [str(ROOT / "examples" / "identify_rig.py"), "--out", "identification"]),
    ("multilink encoders",
     [str(ROOT / "examples" / "arm_encoders.py"), "--out", "multilink/encoders"]),
    ("multilink montecarlo",
     ["-m", "flexjoint.cli", "montecarlo", "two-link-position", "--runs", "200", "--seed", "1",
      "--out", "multilink/montecarlo"]),
)
"""What writes each folder of ``docs/figures`` (arguments of the docs' Python)."""

log = logging.getLogger("mkdocs.hooks.flexjoint")


def inputs_digest(args: list[str]) -> str:
    """SHA-256 of what one figure command reads: the package's ``.py`` and ``.toml``
    files, any script of this repository it runs, and its arguments."""
    digest = hashlib.sha256("\0".join(args).encode())
    scripts = [Path(a) for a in args if a.endswith(".py") and Path(a).is_file()]
    files = sorted(p for p in SOURCES.rglob("*") if p.suffix in (".py", ".toml"))
    for path in [*files, *scripts]:
        digest.update(str(path.relative_to(ROOT)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _output(args: list[str]) -> str:
    """The folder (after ``--out``) or file (the last argument) a command writes."""
    return args[args.index("--out") + 1] if "--out" in args else args[-1]


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def on_pre_build(config: MkDocsConfig) -> None:
    """Generate each figure folder whose inputs changed since it was made."""
    STAMPS.mkdir(parents=True, exist_ok=True)
    for name, args in COMMANDS:
        stamp = STAMPS / (name.replace(" ", "-") + ".sha256")
        digest = inputs_digest(args)
        if stamp.exists() and stamp.read_text(encoding="utf-8") == digest:
            continue
        stamp.unlink(missing_ok=True)  # a failed or interrupted run leaves no stamp
        _remove(FIGURES / _output(args))  # no stale file of an earlier run survives
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, *args], cwd=FIGURES, capture_output=True, text=True, check=False
        )
        if done.returncode != 0:
            raise RuntimeError(f"docs figures: {name} failed:\n{done.stderr[-2000:]}")
        stamp.write_text(digest, encoding="utf-8")
        log.info("docs figures: %s in %.1f s", name, time.perf_counter() - start)


def home_page(readme: str) -> str:
    """The README as the site's home page."""
    text = re.sub(r"\]\(docs/([^)]+)\)", r"](\1)", readme)
    return text + (
        "\n## Fig. 5, reproduced\n\n"
        "Generated during this site's build by `flexjoint reproduce`.\n\n"
        "![Fig. 5: trajectory tracking](figures/reproduce/paper-tracking/fig5.png)\n"
    )


def on_files(files: Files, config: MkDocsConfig) -> Files:
    """Add the home page made from the README."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    files.append(File.generated(config, "index.md", content=home_page(readme)))
    return files
