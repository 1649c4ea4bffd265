"""The slip-before-fall figures (studies/slip_before_fall.py) on a hand-worked case."""

import numpy as np

from studies import slip_before_fall as sbf

NAN = np.nan


def test_failed_lifts_that_slipped_first_are_counted_with_their_lead_and_successes_are_false_alarms():
    valid = [True, True, True, True, True, True, False]
    label = [0, 0, 0, 0, 1, 1, -1]
    onset = [0.05, 0.30, NAN, NAN, NAN, 0.10, 0.0]
    fall = [0.25, 0.20, 0.15, NAN, NAN, NAN, 0.1]
    summary = sbf.summarise(valid, label, onset, fall)
    # Three failed lifts fell; only the first slipped before it (0.20 s ahead); the second slipped
    # after, the third never; the fourth failure never fell. One of two successes slipped.
    assert summary["fell"] == 3 and summary["failed"] == 4 and summary["held"] == 2
    assert summary["slip_before_fall"]["count"] == 1 and summary["slip_before_fall"]["of"] == 3
    assert np.isclose(summary["lead_s"]["median"], 0.20)
    assert summary["failed_without_fall"] == 1
    assert summary["false_alarms"]["count"] == 1 and summary["false_alarms"]["of"] == 2
    low, high = summary["slip_before_fall"]["wilson_95"]
    assert low < 1 / 3 < high
    text = " ".join(sbf.lines(summary))
    assert "1 of 3 (33%" in text and "200 ms before the fall" in text and "1 of 2 (50%" in text


def test_nothing_to_count_is_said_not_divided_by_zero():
    summary = sbf.summarise([True], [1], [NAN], [NAN])
    assert summary["slip_before_fall"]["of"] == 0 and summary["lead_s"] is None
    assert "none to count" in " ".join(sbf.lines(summary))


def test_the_study_report_has_the_slip_and_marker_sections_only_when_measured(tmp_path):
    from studies.reproduction import report

    assert report.slip_section(tmp_path) == []  # no collection: nothing to say
    text = "\n".join(report.gelsight_markers_section(tmp_path))
    assert "Not run for this study: `python studies/gelsight_marker_drag.py" in text
    folder = tmp_path / report.GELSIGHT_MARKERS_DIR
    folder.mkdir()
    (folder / "markers.md").write_text("| drag, mm | traction carried, N |\n")
    (folder / "markers.png").write_bytes(b"")
    text = "\n".join(report.gelsight_markers_section(tmp_path))
    assert "| drag, mm |" in text and "gelsight-markers/markers.png" in text
