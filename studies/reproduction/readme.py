"""Put a study's Results section into the README:

    python -m studies.reproduction.readme STUDY [--readme README.md]

The study writes STUDY/results.md beside its report (studies/reproduction/summary.py); this
replaces the text between the README's two markers (summary.BEGIN and summary.END) with it and
leaves every other line as it was. A README without exactly one pair of markers, or a study
without results.md, is an error that names the problem and changes nothing.
"""

import argparse
import sys
from pathlib import Path

from drake_grasp import storage
from studies.reproduction.summary import BEGIN, END, RESULTS


def with_results(readme_text: str, results_text: str, readme_name: str = "README") -> str:
    """readme_text with the text between its markers replaced by results_text."""
    if readme_text.count(BEGIN) != 1 or readme_text.count(END) != 1:
        raise ValueError(f"{readme_name}: needs exactly one line {BEGIN!r} and one {END!r} around its Results "
                         f"(found {readme_text.count(BEGIN)} and {readme_text.count(END)})")
    head, _, rest = readme_text.partition(BEGIN)
    old, _, tail = rest.partition(END)
    if not old.startswith("\n") or head[-1:] not in ("", "\n"):
        raise ValueError(f"{readme_name}: the marker {BEGIN!r} must be a line of its own")
    # Blank lines about the block: a marker right after a table's last row would read as a row.
    return f"{head}{BEGIN}\n\n{results_text.strip()}\n\n{END}{tail}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", type=Path, help="a study's output folder (drake-grasp study --out)")
    parser.add_argument("--readme", type=Path, default=Path("README.md"))
    args = parser.parse_args(argv)
    results = args.study / RESULTS
    try:
        if not results.is_file():
            raise ValueError(f"{results}: not found; a finished `drake-grasp study --out {args.study}` writes it "
                             f"(rerun the same command, or add --redo figures, for a study made before it did)")
        if not args.readme.is_file():
            raise ValueError(f"{args.readme}: not found")
        text = with_results(args.readme.read_text(), results.read_text(), str(args.readme))
    except ValueError as error:
        print(f"readme: error: {error}", file=sys.stderr)
        return 2
    storage.write_text(args.readme, text)
    print(f"{args.readme}: Results from {results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
