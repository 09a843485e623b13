"""The guidance core stays pure: importing it loads neither zenoh, pymunk nor pydantic."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_guidance_imports_no_transport_physics_or_models() -> None:
    code = (
        "import json, sys\n"
        "import services.guidance\n"
        "import services.guidance.batch, services.guidance.avoidance\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    loaded = set(json.loads(out.stdout))
    assert "services.guidance.pursuer" in loaded
    # numba only with the batch kernel, on BatchPursuer's first step: an agent never pays it.
    for banned in ("zenoh", "pymunk", "pydantic", "mcap", "yaml", "numba"):
        assert not any(m == banned or m.startswith(banned + ".") for m in loaded), banned


def test_package_inits_stay_empty() -> None:
    for init in (ROOT / "services" / "__init__.py", ROOT / "pursuit_msgs" / "__init__.py"):
        assert init.read_text().strip() == ""
