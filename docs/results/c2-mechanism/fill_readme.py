"""Fill README.md's tables from data/ (run after make_tables.py's inputs change): replaces the
blocks between <!-- NAME --> and <!-- /NAME --> markers."""
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import make_tables as mt  # noqa: E402

here = Path(__file__).parent
data = here / "data"
light = sorted(data.glob("light_n*.json"), key=lambda p: int(p.stem.split("_n")[1]))
blocks = {
    "ROWS": mt.rows_table(data),
    "LIGHT": "\n".join(mt.light_table(light).split("\n") + ([mt.light_runs_table(data)] if mt.light_runs_table(data) else [])),
    "RANK": mt.rank_table(data),
    "RANK50": mt.rank_table(data, "n50"),
}
text = (here / "README.md").read_text()
for name, table in blocks.items():
    text = re.sub(rf"<!-- {name} -->.*?<!-- /{name} -->", f"<!-- {name} -->\n{table}\n<!-- /{name} -->", text, flags=re.S)
(here / "README.md").write_text(text)
(here / "tables.md").write_text("\n\n".join(f"## {k}\n\n{v}" for k, v in blocks.items()) + "\n\n## All runs\n\n"
                                + mt.mixed_table(sorted(p for p in data.glob("*.json") if not p.name.startswith("light_"))) + "\n")
