"""`drake-grasp evaluate` and `drake-grasp table2`: grasp selection with a trained model
(docs/decisions.md, "Closed-loop grasp selection").

    drake-grasp evaluate --model RUN|baseline --objects heldout --trials-per-object 10 --out DIR
                         [--policy select|regrasp] [--regrasps K]
                         [--workers K] [--proposer random|cem] [--threshold 0.9] [--max-attempts 50]
                         [--seed 0] [--device cpu|cuda|auto] [--probability calibrated|raw] [--scenario FILE]
                         [--meshcat] [--json]
                         [--backend local|ray] [--ray-address ADDR]
    drake-grasp table2 --models RUN1,RUN2,... --out DIR [--proposers random,cem] [--probabilities calibrated,raw]
                       [--regrasp-models RUN,...] [--regrasps K]
                       [same options]
"""

import json
import os
import sys

from drake_grasp.commands import command_parser
from drake_grasp.commands.option_groups import add_selection_options
from drake_grasp.commands.options import add_option, backend_of, check_workers
from drake_grasp.plans import POLICIES, PROBABILITY_RULES
from drake_grasp.selection.proposers import PROPOSERS
from drake_grasp.selection.regrasp_policy import DEFAULT_REGRASPS

# What the commands run is imported inside them: the CLI imports every command module to build
# its parser, and `drake-grasp --help` should not wait for torch and the object library. A model
# scheme's scorer comes from training (training.scorer.CHECKPOINTS), which imports torch and
# torchvision: that happens before the first camera render, as it must (training/scorer.py).


def register(subparsers):
    parser = command_parser(subparsers, "evaluate", run=run_evaluate,
                            summary="grasp held-out objects with a trained model (or the baseline)")
    parser.add_argument("--model", required=True,
                        help="a training run folder (drake-grasp train --out RUN), or baseline")
    parser.add_argument("--proposer", default="random", choices=PROPOSERS,
                        help="random search (the paper) or cross-entropy search scored by the model")
    parser.add_argument("--probability", default="calibrated", choices=PROBABILITY_RULES,
                        help="threshold the calibrated probability sigmoid(logit / T) (default) or the plain "
                             "sigmoid, the paper's rule")
    parser.add_argument("--policy", default="select", choices=POLICIES,
                        help="select: the paper's grasp selection (default); regrasp: a regrasp model's policy, "
                             "which adjusts a rejected grasp as the model advises (issue 32)")
    parser.add_argument("--regrasps", type=int, default=DEFAULT_REGRASPS,
                        help=f"the regrasp policy's most regrasps before it lifts (default {DEFAULT_REGRASPS})")
    add_option(parser, "meshcat", help="show the trials in Meshcat, in real time (one worker)")
    add_option(parser, "json", help="print the summary as one JSON object")
    add_selection_options(parser)

    table = command_parser(subparsers, "table2", run=run_table2,
                           summary="reproduce Table 2: the baseline and models on held-out objects")
    table.add_argument("--models", required=True, help="comma-separated training run folders")
    table.add_argument("--proposers", default="random",
                       help=f"comma-separated proposers run with every model: {', '.join(PROPOSERS)} (default random)")
    table.add_argument("--probabilities", default="calibrated",
                       help=f"comma-separated probability rules run with every model: "
                            f"{', '.join(PROBABILITY_RULES)} (calibrated: sigmoid(logit / T); raw: the plain "
                            f"sigmoid, the paper's; default calibrated)")
    table.add_argument("--regrasp-models", default="",
                       help="comma-separated regrasp models' run folders (drake-grasp train --model regrasp_... "
                            "--regrasp-data DIR), each run with the regrasp policy beside the other schemes, "
                            "trial by trial")
    table.add_argument("--regrasps", type=int, default=DEFAULT_REGRASPS,
                       help=f"the regrasp policy's most regrasps before it lifts (default {DEFAULT_REGRASPS})")
    add_selection_options(table)


def _plan(args):
    from pydrake.common.yaml import yaml_dump_typed

    from drake_grasp.objects import resolve_objects
    from drake_grasp.scenario import Scenario, load_scenario
    from drake_grasp.selection.runner import EvaluationPlan

    check_workers(args.workers)
    scenario_yaml = yaml_dump_typed(load_scenario(args.scenario), schema=Scenario) if args.scenario else ""
    return EvaluationPlan(object_ids=resolve_objects(args.objects), trials_per_object=args.trials_per_object,
                          seed=args.seed, scenario_yaml=scenario_yaml)


def _loader(models, allow_mixed_sensors: bool = False):
    """The scorer loader of model schemes; None when every scheme is the baseline (no torch then)."""
    if all(model == "baseline" for model in models):
        return None
    from training.scorer import CHECKPOINTS, CheckpointLoader

    return CheckpointLoader(allow_mixed_sensors=True) if allow_mixed_sensors else CHECKPOINTS


def run_evaluate(args) -> int:
    """The paper's grasp selection (Section 4): random proposals around the depth cylinder fit, each
    closed and scored by the model at Tb, lifted once the prediction reaches the threshold. Writes
    evaluation.json and trials.jsonl to --out."""
    from drake_grasp.selection.runner import Scheme, evaluate

    plan, backend = _plan(args), backend_of(args)
    scheme = Scheme(args.model, proposer=args.proposer, threshold=args.threshold, max_attempts=args.max_attempts,
                    device=args.device, reobserve=not args.no_reobserve, probability=args.probability,
                    policy=args.policy, regrasps=args.regrasps, loader=_loader([args.model], args.allow_mixed_sensors))
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
        print(f"meshcat: {meshcat.web_url()}", file=sys.stderr)
    summary = evaluate(plan, scheme, args.out, workers=args.workers or 1, progress=not args.no_progress,
                       meshcat=meshcat, backend=backend)
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"{summary['name']}: success {summary['successes']}/{summary['trials']} ({summary['total_success']:.0%}), "
          f"{summary['mean_attempts']:.2f} attempts per trial (median {summary['median_attempts']:.0f}, "
          f"max {summary['max_attempts_used']}), {summary['status_counts']['gave_up']} gave up, "
          f"{summary['wall_seconds']:.0f} s with {summary['workers']} workers")
    for object_id, stats in summary["per_object"].items():
        print(f"  {object_id:40s} success {stats['success_rate']:4.0%}  attempts {stats['mean_attempts']:.1f}")
    return 0


def run_table2(args) -> int:
    """Runs the data-collection baseline and each model on the same seeded placements and writes
    table2.md, table2.json and table2.png to --out (each scheme's trials in a subfolder; finished
    schemes are reused)."""
    from drake_grasp.selection.table2 import run_table2 as run

    plan, backend = _plan(args), backend_of(args)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    regrasp_models = [m.strip() for m in args.regrasp_models.split(",") if m.strip()]
    if not models:
        raise ValueError("--models is empty")
    proposers = tuple(p.strip() for p in args.proposers.split(",") if p.strip())
    unknown = sorted(set(proposers) - set(PROPOSERS))
    if unknown or not proposers:
        raise ValueError(f"--proposers: unknown {unknown or 'none given'} (known: {', '.join(PROPOSERS)})")
    rules = tuple(p.strip() for p in args.probabilities.split(",") if p.strip())
    unknown = sorted(set(rules) - set(PROBABILITY_RULES))
    if unknown or not rules:
        raise ValueError(f"--probabilities: unknown {unknown or 'none given'} (known: {', '.join(PROBABILITY_RULES)})")
    result = run(models, plan, args.out, loader=_loader(models + regrasp_models, args.allow_mixed_sensors),
                 proposers=proposers, probabilities=rules, regrasp_models=regrasp_models, regrasps=args.regrasps,
                 threshold=args.threshold, max_attempts=args.max_attempts, device=args.device,
                 workers=args.workers or 1, progress=not args.no_progress, reobserve=not args.no_reobserve,
                 backend=backend)
    print(open(os.path.join(args.out, "table2.md")).read(), end="")
    print(f"{result['seconds'] / 60:.1f} min; wrote {args.out}/table2.md, table2.json, table2.png")
    return 0
