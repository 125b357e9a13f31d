import json

from binpick.experiments.schema import SCHEMA_PATH, json_schema


def test_the_published_schema_is_the_models():
    assert json.loads(SCHEMA_PATH.read_text()) == json_schema(), "regenerate: python -m binpick.experiments.schema"
