"""What every benchmark does with its figures: print each row as it comes, write them all as CSV."""
import csv
from pathlib import Path


def print_row(row):
    print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)


def write_table(rows, path):
    """Writes the rows (dicts with the same keys) to a CSV file, creating its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")
