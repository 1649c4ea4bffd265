"""What the slip indicator adds to a step of the lift and the hold (drake_grasp/slip.py): CPU per
sample of SlipWatch.sample, with the plant's kinematics caches invalidated before each as a
step would.

    python benchmarks/bench_slip_watch.py [--samples 2000]

Compare the figure with a contact step's 1.8-3.3 ms (docs/decisions.md, "Where a step goes").
"""

import argparse
import sys
import time

SMALL_IMAGES = "cameras:\n  kinect_color: {width: 32, height: 18}\n  kinect_depth: {width: 32, height: 26}\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2000)
    args = parser.parse_args(argv)
    from drake_grasp import slip
    from drake_grasp.scenario import load_scenario
    from drake_grasp.station import build_station

    station = build_station(load_scenario(data=SMALL_IMAGES))
    context = station.diagram.CreateDefaultContext()
    watch = slip.SlipWatch(station, station.plant.GetFrameByName("grasp_center"), 0.0, context)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    q = station.plant.GetPositions(plant_context)
    start = time.process_time()
    for k in range(args.samples):
        context.SetTime(k * slip.SAMPLE_S / 5)
        station.plant.SetPositions(plant_context, q)  # a new state: the poses and velocities are recomputed
        watch.sample(context)
    print(f"SlipWatch.sample: {1e3 * (time.process_time() - start) / args.samples:.3f} ms of CPU per sample "
          f"({args.samples} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
