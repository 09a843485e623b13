"""The pursuit profile: a schema per wire key, none elsewhere."""

from __future__ import annotations

import json

from pursuit_msgs import keys
from services.log.profile import schema_for_topic


def test_schema_for_topic() -> None:
    assert schema_for_topic(keys.scene_key()) is None
    assert schema_for_topic("some/other") is None
    schema = schema_for_topic(keys.status_key("w1", "r9"))
    assert schema is not None and json.loads(schema.data)["title"] == "AgentStatus"
