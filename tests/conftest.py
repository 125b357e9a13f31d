import os
import sys

import pytest

# The tests mirror the package (tests/cell/, tests/perception/, ...; tests/house/ for the layout rules); cost is the
# slow marker, not a folder. Their shared helpers stay here.
sys.path.insert(0, os.path.dirname(__file__))

os.environ.setdefault("BINPICK_CACHE", os.path.join(os.path.dirname(__file__), "..", ".cache", "binpick"))


@pytest.fixture(scope="session")
def default_config():
    from binpick.config import load_config

    return load_config()


def pytest_sessionfinish(session, exitstatus):
    """Every report.json the tests wrote validates against the published schema
    (binpick/experiments/report.schema.json).

    Reports land under pytest's base temp directory (tmp_path and friends), or as the fallback report when
    a test fills the out directory's disk.
    """
    import json
    from pathlib import Path

    factory = getattr(session.config, "_tmp_path_factory", None)
    if factory is None:
        return
    import jsonschema

    root = Path(factory.getbasetemp())
    from binpick.experiments.schema import SCHEMA_PATH

    schema = json.loads(SCHEMA_PATH.read_text())
    validator = jsonschema.Draft202012Validator(schema)
    bad, checked = [], 0
    for path in [*root.rglob("report.json"), *root.rglob("binpick-report-*.json")]:
        try:
            report = json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # the tests that tear files on purpose check those themselves
        checked += 1
        errors = sorted(validator.iter_errors(report), key=lambda e: list(e.path))
        if errors:
            bad.append(f"{path}: {'/'.join(map(str, errors[0].path))}: {errors[0].message}")
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(f"report schema: {checked} report.json files checked, {len(bad)} invalid")
    if bad:
        if reporter is not None:
            for line in bad[:10]:
                reporter.write_line(f"  invalid report: {line}")
        session.exitstatus = 1
