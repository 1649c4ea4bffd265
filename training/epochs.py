"""The parts of training by epochs (a trained trunk; training/train.py puts them together): the
learning-rate schedule, the seeded network, this process's loader, one epoch, and the BatchNorm
re-estimation after the last. Launched by torchrun each rank trains on its share of every epoch,
through DistributedDataParallel.
"""

import time

import torch
from torch import nn

from training.cache import build_cache
from training.dataset import make_loader
from training.evaluate import autocast, to_device
from training.models import GraspNet


def lr_at(step: int, total_steps: int, *, lr: float, decay_at: float = 0.5, factor: float = 0.1) -> float:
    """The learning rate for optimiser step `step` of `total_steps`: `lr`, then `lr * factor`
    from step decay_at * total_steps on."""
    return lr * factor if step >= decay_at * total_steps else lr


def seeded_model(variant: str, model_config, *, seed: int, device: torch.device, world: int):
    """The network with its initial weights from `seed` (the global generator untouched), on
    `device`; wrapped for DistributedDataParallel when `world` processes train together."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = GraspNet(variant, model_config).to(device)
    if device.type == "cuda":
        model = model.to(memory_format=torch.channels_last)
    if world > 1:
        model = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    return model


def shared_resize_cache(data_dir, trials, data_config, folder, *, rank: int, world: int, progress: bool):
    """The resize cache (training/cache.py) of `trials` in `folder`: rank 0 builds it, then the
    other ranks of a torchrun launch open what it wrote."""
    if rank == 0:
        cache = build_cache(data_dir, trials, data_config, folder, num_workers=data_config.num_workers,
                            progress=progress)
    if world > 1:
        torch.distributed.barrier()
        cache = build_cache(data_dir, trials, data_config, folder, progress=False)
    return cache


def rank_loader(dataset, *, batch_size: int, num_workers: int, seed: int, device: torch.device, rank: int,
                world: int):
    """This process's share of every epoch of `dataset` (a GraspDataset), shuffled from `seed`."""
    return make_loader(dataset, batch_size=batch_size, shuffle=True, seed=seed, num_workers=num_workers,
                       pin_memory=device.type == "cuda", rank=rank, world_size=world,
                       drop_last=len(dataset) > batch_size * world)


def run_epoch(model, batches, optimizer, train_config, device, *, first_step: int, total_steps: int,
              progress: bool = False) -> tuple:
    """One pass over `batches` (a loader, or a tqdm around one); returns (metrics, next step)."""
    loss_fn = nn.BCEWithLogitsLoss()
    model.train()
    start, step = time.perf_counter(), first_step
    loss_sum, correct, seen = 0.0, 0, 0
    for batch in batches:
        for group in optimizer.param_groups:
            group["lr"] = lr_at(step, total_steps, lr=train_config.lr, decay_at=train_config.lr_decay_at,
                                factor=train_config.lr_decay_factor)
        batch = to_device(batch, device)
        with autocast(device, train_config.amp):
            logits = model(batch)  # (B,)
            loss = loss_fn(logits.float(), batch["label"])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
        n = len(batch["label"])
        loss_sum += loss.detach() * n  # on the device: no synchronisation per step
        correct += ((logits.detach() >= 0) == (batch["label"] >= 0.5)).sum()
        seen += n
        if progress and step % 10 == 0 and hasattr(batches, "set_postfix"):
            batches.set_postfix(loss=f"{float(loss_sum) / seen:.3f}", acc=f"{int(correct) / seen:.3f}")
    seconds = time.perf_counter() - start
    return {"lr": optimizer.param_groups[0]["lr"], "loss": float(loss_sum) / max(seen, 1),
            "train_accuracy_running": int(correct) / max(seen, 1), "samples": seen, "seconds": seconds,
            "samples_per_s": seen / seconds if seconds else 0.0}, step


@torch.no_grad()
def recalibrate_batchnorm(model, loader, device, max_batches: int, amp: bool = False) -> None:
    """Re-estimates every BatchNorm's running mean and variance with the final weights, as the
    plain average over up to `max_batches` training batches ("precise BN"). The running averages
    kept during training trail the weights: on small datasets (tens of steps) evaluation-mode
    predictions can collapse to one class although training-mode ones are right."""
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    if not norms:
        return
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
    was_training = model.training
    model.train()
    for count, batch in enumerate(loader):
        if count == max_batches:
            break
        with autocast(device, amp):
            model(to_device(batch, device))
    for m, momentum in zip(norms, momenta):
        m.momentum = momentum
    model.train(was_training)
