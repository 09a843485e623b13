"""The real clients of `pursuit view` that the tests drive: node scripts in tests/js/ (a
Foxglove WebSocket client, Foxglove's published JSON Schemas, headless chromium through
playwright-core). `make test-deps` installs them (npm ci, apt-get install chromium); where
that could not happen the tests that need them skip, saying why."""

from __future__ import annotations

import functools
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from tests.support.processes import REPO

JS_DIR = REPO / "tests" / "js"
CHROMIUM = Path("/usr/bin/chromium")


def node_missing(
    packages: tuple[str, ...] = (
        "@foxglove/ws-protocol",
        "@foxglove/schemas",
        "ajv",
        "ws",
        "playwright-core",
    ),
) -> str | None:
    """Why the node clients (of `packages`) cannot run, or None when they can."""
    if shutil.which("node") is None:
        return "node is not installed"
    for package in packages:
        if not (JS_DIR / "node_modules" / package / "package.json").is_file():
            return f"tests/js/node_modules has no {package}: run `make test-deps`"
    return None


MCAP_READER = ("@mcap/core", "@foxglove/wasm-zstd")
"""What tests/js/mcap_read.mjs needs: the MCAP library Foxglove reads logs with, and the zstd
decoder Foxglove gives it."""


def chromium_missing() -> str | None:
    """Why the browser tests cannot run, or None when they can."""
    reason = node_missing()
    if reason is not None:
        return reason
    if not CHROMIUM.is_file():
        return f"{CHROMIUM} is not installed (`make test-deps` runs apt-get install chromium)"
    return None


def require_node() -> None:
    reason = node_missing()
    if reason is not None:
        pytest.skip(reason)


def require_mcap_reader() -> None:
    reason = node_missing(MCAP_READER)
    if reason is not None:
        pytest.skip(reason)


def require_chromium() -> None:
    reason = chromium_missing()
    if reason is not None:
        pytest.skip(reason)


def run_js(script: str, *args: str, timeout: float = 60.0) -> dict[str, Any]:
    """Run tests/js/SCRIPT with node and return the JSON object it prints; fails the test
    (with its output) when it prints none."""
    done = subprocess.run(
        ["node", str(JS_DIR / script), *args],
        cwd=JS_DIR,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        pytest.fail(f"{script} printed no result (status {done.returncode}):\n{done.stderr}")
    result: dict[str, Any] = json.loads(lines[-1])
    result["_status"] = done.returncode
    result["_stderr"] = done.stderr
    return result


@functools.cache
def foxglove_schema(name: str = "SceneUpdate") -> dict[str, Any]:
    """Foxglove's own JSON Schema of foxglove.NAME, as the @foxglove/schemas package ships it."""
    require_node()
    done = subprocess.run(
        ["node", str(JS_DIR / "export_schema.mjs"), name],
        cwd=JS_DIR,
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    )
    schema: dict[str, Any] = json.loads(done.stdout)
    return schema
