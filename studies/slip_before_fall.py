"""Do failed lifts slip before the object falls, and how early (issue 30, item 5)?

    python studies/slip_before_fall.py --data <collection> [--out DIR]

Reads a collection's slip record (drake_grasp/slip.py: the larger pad's slip speed and the
object's lag behind the gripper, every 10 ms from the lift's start; the slip onset and the fall
in seconds from it) and reports, over the valid trials:
  - failed lifts that fell (lagged past the success rule's margin): the share whose slip began
    before the fall, with its 95% Wilson interval, and the lead time (fall - onset: median and
    quartiles);
  - failed lifts that never fell (they rose, but without both gels on the object at Tc, or the
    object climbed back): how many;
  - successful lifts: the share that showed slip anyway (false alarms of the indicator), with
    its Wilson interval.
The study report puts the same section under its collection's results when the collection
recorded slip (studies/reproduction/report.py).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from drake_grasp import storage
from drake_grasp.dataset import Dataset
from drake_grasp.slip import SAMPLE_S, SLIP_SPEED_M_PER_S, SLIP_SUSTAIN_S
from drake_grasp.stats import wilson_interval

SLIP_KEYS = ("outcome/slip_onset_s", "outcome/fall_s", "lift/slip_speed")


def recorded(dataset: Dataset) -> bool:
    """Whether the collection recorded slip (datasets from before drake_grasp/slip.py did not)."""
    return all(dataset.has(key) for key in SLIP_KEYS)


def summarise(valid, label, onset_s, fall_s, speed=None) -> dict:
    """The module docstring's figures from per-trial arrays (NaN onset or fall: none); with the
    slip-speed series (trials, samples), also the peak speeds: before the fall in the lifts that
    fell, over the whole lift and hold in the successful ones (median and 90th percentile, m/s)."""
    valid, label = np.asarray(valid, bool), np.asarray(label)
    onset_s, fall_s = np.asarray(onset_s, float), np.asarray(fall_s, float)
    failed, held = valid & (label == 0), valid & (label == 1)
    fell = failed & ~np.isnan(fall_s)
    early = fell & (onset_s < fall_s)  # NaN onset compares False: no slip before the fall
    lead = (fall_s - onset_s)[early]
    alarms = held & ~np.isnan(onset_s)

    def share(k, n):
        return {"count": int(k), "of": int(n), "share": k / n if n else None,
                "wilson_95": list(wilson_interval(int(k), int(n))) if n else None}

    peaks = None
    if speed is not None:
        speed = np.asarray(speed, float)
        before = [np.nanmax(speed[i, : int(round(fall_s[i] / SAMPLE_S)) + 1]) for i in np.flatnonzero(fell)]
        during = [np.nanmax(speed[i]) for i in np.flatnonzero(held) if not np.isnan(speed[i]).all()]
        peaks = {name: [float(q) for q in np.percentile(values, [50, 90])] if values else None
                 for name, values in (("fell_before_fall", before), ("held", during))}
    return {"fell": int(fell.sum()), "failed": int(failed.sum()), "held": int(held.sum()), "peak_speed": peaks,
            "slip_before_fall": share(early.sum(), fell.sum()),
            "lead_s": {"median": float(np.median(lead)), "quartiles": [float(q) for q in np.percentile(lead, [25, 75])]}
            if len(lead) else None,
            "failed_without_fall": int((failed & np.isnan(fall_s)).sum()),
            "false_alarms": share(alarms.sum(), held.sum())}


def summarise_dataset(dataset: Dataset) -> dict:
    return summarise(dataset.column("valid"), dataset.column("label"), dataset.column("outcome/slip_onset_s"),
                     dataset.column("outcome/fall_s"), dataset.column("lift/slip_speed"))


def _share_text(entry: dict) -> str:
    if not entry["of"]:
        return "none to count"
    low, high = entry["wilson_95"]
    return (f"{entry['count']} of {entry['of']} ({100 * entry['share']:.0f}%, 95% Wilson "
            f"{100 * low:.0f}-{100 * high:.0f}%)")


def lines(summary: dict) -> list:
    """The report's paragraph."""
    lead = summary["lead_s"]
    lead_text = (f"the slip began a median {1e3 * lead['median']:.0f} ms before the fall (quartiles "
                 f"{1e3 * lead['quartiles'][0]:.0f}-{1e3 * lead['quartiles'][1]:.0f} ms)" if lead else
                 "no lead time to report")
    return [f"Slip indicator (drake_grasp/slip.py: the object's speed relative to a gel along its face above "
            f"{1e3 * SLIP_SPEED_M_PER_S:.0f} mm/s for {1e3 * SLIP_SUSTAIN_S:.0f} ms; a fall: the object lagging "
            f"the gripper past the success rule's margin): of the {summary['fell']} failed lifts that fell, "
            f"{_share_text(summary['slip_before_fall'])} slipped before the fall; {lead_text}. "
            f"{summary['failed_without_fall']} of the {summary['failed']} failed lifts never fell. Of the "
            f"{summary['held']} successful lifts, {_share_text(summary['false_alarms'])} showed slip anyway"
            + _peaks_text(summary.get("peak_speed")) + "."]


def _peaks_text(peaks) -> str:
    if not peaks or not peaks["fell_before_fall"] or not peaks["held"]:
        return ""
    (f50, f90), (h50, h90) = peaks["fell_before_fall"], peaks["held"]
    return (f" (peak slip speed, median and 90th percentile: {1e3 * f50:.0f} and {1e3 * f90:.0f} mm/s before the fall "
            f"in the lifts that fell, {1e3 * h50:.1f} and {1e3 * h90:.1f} mm/s over the successful lifts)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True, help="a collection (drake-grasp collect --out DIR)")
    parser.add_argument("--out", help="folder for slip.md and slip.json (default: print only)")
    args = parser.parse_args(argv)
    dataset = Dataset(args.data)
    if not recorded(dataset):
        raise SystemExit(f"{args.data}: this collection recorded no slip (it predates drake_grasp/slip.py); "
                         f"collect it again to measure slip")
    summary = summarise_dataset(dataset)
    text = lines(summary)
    print("\n".join(text))
    if args.out:
        out = Path(args.out)
        storage.write_text(out / "slip.md", "\n".join(text) + "\n")
        storage.write_text(out / "slip.json", json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
