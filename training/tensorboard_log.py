"""TensorBoard event files for a training run, written beside its metrics.json.

Every epoch's scalars (loss, running training accuracy, learning rate, throughput; test
accuracy and calibration error, of the plain sigmoid, when the epoch was evaluated) and the final
test figures (with the fitted temperature, training/calibration.py: the calibration error with
and without it) go to
`events.out.tfevents.*` in the run's folder, so `tensorboard --logdir RUN` (or the folder above
several runs, e.g. a Table 1 output) draws them. metrics.json stays the record the project reads;
the event files are for watching.

TensorBoard is optional (the `tensorboard` extra: `pip install 'drake_grasp[tensorboard]'`):
without it training runs as before, writes no event files and says so once per process.
"""

import sys
from pathlib import Path

# (TensorBoard tag, key of an epoch record in metrics.json)
EPOCH_SCALARS = (
    ("loss/train", "loss"),
    ("accuracy/train_running", "train_accuracy_running"),
    ("learning_rate", "lr"),
    ("throughput/samples_per_s", "samples_per_s"),
    ("accuracy/test", "test_accuracy"),
    ("calibration_error/test", "test_calibration_error"),
)
# (tag, key of a metrics.json "history" record): a frozen trunk's head, every train.select_every steps
HISTORY_SCALARS = (
    ("loss/train", "loss"),
    ("accuracy/train_running", "train_accuracy_running"),
    ("learning_rate", "lr"),
    ("loss/heldout", "heldout_loss"),
    ("accuracy/heldout", "heldout_accuracy"),
)
# (tag, key of metrics.json): the final model's test figures, at the last epoch's step
FINAL_SCALARS = (
    ("final/test_accuracy", "test_accuracy"),
    ("final/test_calibration_error", "test_calibration_error"),
    ("final/test_calibration_error_uncalibrated", "test_calibration_error_uncalibrated"),
    ("final/temperature", "temperature"),
)
EVENT_FILE_PATTERN = "events.out.tfevents.*"
INSTALL_HINT = "pip install 'drake_grasp[tensorboard]'"

_notice_given = False


def summary_writer_class():
    """torch's SummaryWriter, or None when the tensorboard package is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # torch raises it when `tensorboard` is missing
        return None
    return SummaryWriter


def _notice_once() -> None:
    global _notice_given
    if not _notice_given:
        print(f"note: tensorboard is not installed, so training writes metrics.json only ({INSTALL_HINT} "
              "for event files)", file=sys.stderr, flush=True)
        _notice_given = True


class RunLog:
    """The event files of one run: `epoch(record)` after each epoch, `final(metrics, step)` once,
    then `close()`. Does nothing (after one notice) where TensorBoard is absent or `enabled` is
    false (the ranks other than 0 of a distributed run)."""

    def __init__(self, out_dir, *, enabled: bool = True):
        self._writer = None
        if not enabled:
            return
        writer_class = summary_writer_class()
        if writer_class is None:
            _notice_once()
            return
        out_dir = Path(out_dir)
        # A rerun into the same folder replaces metrics.json; its curves replace the old ones too,
        # instead of being drawn over them.
        for old in out_dir.glob(EVENT_FILE_PATTERN):
            old.unlink()
        self._writer = writer_class(log_dir=str(out_dir))

    @property
    def active(self) -> bool:
        return self._writer is not None

    def _scalars(self, pairs, values: dict, step: int) -> None:
        for tag, key in pairs:
            value = values.get(key)
            if isinstance(value, (int, float)):
                self._writer.add_scalar(tag, float(value), step)

    def epoch(self, record: dict) -> None:
        if self.active:
            self._scalars(EPOCH_SCALARS, record, record["epoch"])
            self._writer.flush()  # a run being watched shows each epoch as it ends

    def step(self, record: dict) -> None:
        if self.active:
            self._scalars(HISTORY_SCALARS, record, record["step"])
            self._writer.flush()

    def final(self, metrics: dict, step: int) -> None:
        if self.active:
            self._scalars(FINAL_SCALARS, metrics, step)

    def close(self) -> None:
        if self.active:
            self._writer.close()
            self._writer = None


def read_scalars(run_dir) -> dict:
    """{tag: [(step, value), ...]} from a run folder's event files (TensorBoard's own reader)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})  # 0: keep every point
    accumulator.Reload()
    return {tag: [(event.step, event.value) for event in accumulator.Scalars(tag)]
            for tag in accumulator.Tags()["scalars"]}
