"""Where binpick's own files are: the packaged assets (robots, objects, default configs) inside the package, so
that an installed wheel runs anywhere; and the working directory, where runs write their logs."""

from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
ASSETS = PACKAGE / "description"  # robots/, objects/, configs/ beside the cell's description
CONFIG_DIR = ASSETS / "configs"
ROBOTS_DIR = ASSETS / "robots"
OBJECTS_DIR = ASSETS / "objects"


def asset(path: str | Path) -> Path:
    """A path as a config gives it: absolute as it is; relative, a packaged asset where one is there (robots/...),
    else relative to the working directory."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    packaged = ASSETS / p
    return packaged if packaged.exists() else Path.cwd() / p
