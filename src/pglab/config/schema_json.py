"""The JSON schema of params.yaml, generated from the models: ``pglab schema > docs/params.schema.json``.

Editors read it through the ``# yaml-language-server: $schema=docs/params.schema.json`` line at
the top of params.yaml (completion, the descriptions on hover, ranges and unknown keys flagged);
``tests/test_params_schema.py`` checks the committed file is current.
"""

from __future__ import annotations

import json

from pglab.config.params import json_schema


def render() -> str:
    """docs/params.schema.json's text: the schema as indented JSON, keys in the models' order."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


def main() -> int:
    print(render(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
