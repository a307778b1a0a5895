"""The docs that are generated from the code stay identical to what the code generates."""
from pathlib import Path

from envs.config import ENV_CONFIG

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_env_config_table_is_the_generated_one():
    text = (DOCS / "env.md").read_text()
    start = text.index("<!-- config-table")
    table = text[text.index("\n", start) + 1:text.index("<!-- /config-table -->")].strip()
    assert table == ENV_CONFIG.markdown().strip(), "run `python -m envs.config` and paste its table into docs/env.md"
