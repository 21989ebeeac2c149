"""The README's topic table is exactly the one the contract generates."""
from pathlib import Path

from khalasi_msgs_py import topic_table_markdown

README = Path(__file__).resolve().parents[1] / "README.md"
BEGIN, END = "<!-- topics:begin -->", "<!-- topics:end -->"


def test_readme_topic_table_matches_contract():
    text = README.read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1, f"README needs one {BEGIN} ... {END} block"
    table = text.split(BEGIN, 1)[1].split(END, 1)[0]
    assert table.strip("\n") == topic_table_markdown().strip("\n"), (
        "README topic table is stale; paste khalasi_msgs_py.contract.topic_table_markdown() between the markers")
