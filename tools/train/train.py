#!/usr/bin/python3
"""Trains one segmentation network on the simulator's export and writes the checkpoint.

  /usr/bin/python3 tools/train/train.py --net projection --data DIR --out CKPT.pt [--epochs N]
      [--minutes M] [--seed S]

Seeded (torch, numpy), one progress line per epoch, a final metrics line (validation Dice per
class). Loss: class-weighted cross-entropy + soft Dice over the foreground classes (the paper used
BCE for the projection net and cross-entropy + focal loss for the B-scan net; the Dice term plays the
focal term's part for the thin ILM/RPE classes). Stops after --epochs or --minutes, whichever first,
keeping the last epoch's weights. Validation: the samples whose name hashes into the
--validation-fraction (stable as exports grow).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from dataset import is_validation, iter_samples, network_pair, prepare  # noqa: E402
from ioct_nets import SPECS, build, parameter_count  # noqa: E402

CLASS_WEIGHTS = {"projection": (1.0, 3.0), "bscan": (1.0, 3.0, 4.0, 3.0)}


def dice_per_class(pred: np.ndarray, labels: np.ndarray, class_count: int) -> list[float]:
    out = []
    for c in range(class_count):
        p, t = pred == c, labels == c
        denominator = p.sum() + t.sum()
        out.append(float(2.0 * (p & t).sum() / denominator) if denominator else float("nan"))
    return out


def loss_fn(logits: torch.Tensor, labels: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    ce = F.cross_entropy(logits, labels, weight=weights)
    prob = torch.softmax(logits, dim=1)[:, 1:]
    onehot = F.one_hot(labels, logits.shape[1]).permute(0, 3, 1, 2)[:, 1:].float()
    inter = (prob * onehot).sum(dim=(0, 2, 3))
    dice = 1.0 - (2.0 * inter + 1.0) / (prob.sum(dim=(0, 2, 3)) + onehot.sum(dim=(0, 2, 3)) + 1.0)
    return ce + dice.mean()


def evaluate(net, prepared, spec) -> tuple[float, list[float]]:
    net.eval()
    losses, preds, labels_all = [], [], []
    weights = torch.tensor(CLASS_WEIGHTS[spec.name])
    with torch.no_grad():
        for start in range(0, len(prepared), 32):
            batch = [network_pair(p, spec, None) for p in prepared[start:start + 32]]
            x = torch.from_numpy(np.stack([b[0] for b in batch]))[:, None]
            y = torch.from_numpy(np.stack([b[1] for b in batch]))
            logits = net(x)
            losses.append(float(loss_fn(logits, y, weights)) * len(batch))
            preds.append(logits.argmax(1).numpy())
            labels_all.append(y.numpy())
    dice = dice_per_class(np.concatenate(preds), np.concatenate(labels_all), spec.class_count)
    return sum(losses) / len(prepared), dice


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--net", choices=sorted(SPECS), required=True)
    parser.add_argument("--data", required=True, action="append",
                        help="ioct-sim dataset export folder (repeat for several)")
    parser.add_argument("--out", required=True, help="checkpoint path (.ckpt)")
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--minutes", type=float, default=25.0,
                        help="wall-clock budget of the training loop (the learning-rate schedule spans it)")
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--validation-fraction", type=float, default=0.15)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--limit", type=int, default=None, help="use at most this many samples per export")
    parser.add_argument("--grow-minutes", type=float, default=0.0,
                        help="re-scan the exports for new samples before each epoch for this long")
    parser.add_argument("--min-samples", type=int, default=32, help="wait for this many to start")
    args = parser.parse_args()

    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    spec = SPECS[args.net]
    t0 = time.monotonic()
    # Prepared at load time (network-size labels, half-size images) so full-size images never pile up.
    # With --grow-minutes the exports are re-scanned before each epoch, so training can start while
    # the simulator is still writing them (a sample counts once its meta JSON is complete).
    train_p, val_p, val_names, seen = [], [], [], set()

    def scan() -> int:
        added = 0
        for d in args.data:
            for s in iter_samples(d, args.limit, skip=seen):
                seen.add(s.name)
                if is_validation(s.name, args.validation_fraction):
                    val_p.append(prepare(s, spec))
                    val_names.append(s.name)
                else:
                    train_p.append(prepare(s, spec))
                added += 1
        return added

    while scan() < args.min_samples or not val_p:
        if time.monotonic() - t0 > args.grow_minutes * 60:
            raise SystemExit(f"[{args.net}] only {len(seen)} samples in {args.data}; need {args.min_samples}")
        time.sleep(20)
    print(f"[{args.net}] {len(train_p)} training / {len(val_p)} validation samples from {args.data}, "
          f"loaded in {time.monotonic() - t0:.0f} s", flush=True)

    net = build(spec)
    print(f"[{args.net}] SmallUNet channels {spec.channels}, {parameter_count(net)} parameters, "
          f"input {spec.input_width_px}x{spec.input_height_px} px", flush=True)
    optimizer = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4)
    budget_s = args.minutes * 60.0

    def learning_rate(elapsed_s: float) -> float:
        """Warm-up over the first 5 % of the time budget, then cosine decay to 1 % (time-based, since
        the epoch count follows from the budget and the growing data)."""
        f = min(1.0, elapsed_s / budget_s)
        if f < 0.05:
            return args.lr * (0.1 + 0.9 * f / 0.05)
        return args.lr * (0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * (f - 0.05) / 0.95)))

    weights = torch.tensor(CLASS_WEIGHTS[spec.name])
    best = (float("inf"), None, -1)
    t_train = time.monotonic()
    for epoch in range(args.epochs):
        if epoch > 0 and time.monotonic() - t0 < args.grow_minutes * 60:
            added = scan()
            if added:
                print(f"[{args.net}] +{added} samples: {len(train_p)} training / {len(val_p)} validation",
                      flush=True)
        steps_per_epoch = max(1, len(train_p) // args.batch)
        net.train()
        order = rng.permutation(len(train_p))
        running = 0.0
        for step in range(steps_per_epoch):
            batch = [network_pair(train_p[i], spec, rng)
                     for i in order[step * args.batch:(step + 1) * args.batch]]
            x = torch.from_numpy(np.stack([b[0] for b in batch]))[:, None]
            y = torch.from_numpy(np.stack([b[1] for b in batch]))
            for group in optimizer.param_groups:
                group["lr"] = learning_rate(time.monotonic() - t_train)
            optimizer.zero_grad()
            loss = loss_fn(net(x), y, weights)
            loss.backward()
            optimizer.step()
            running += float(loss)
        val_loss, dice = evaluate(net, val_p, spec)
        elapsed = time.monotonic() - t_train
        if val_loss < best[0]:
            best = (val_loss, None, epoch)
        dice_text = " ".join(f"{n}={d:.3f}" for n, d in zip(spec.class_names, dice))
        print(f"[{args.net}] epoch {epoch + 1}/{args.epochs} train_loss {running / steps_per_epoch:.4f} "
              f"val_loss {val_loss:.4f} dice {dice_text} lr {optimizer.param_groups[0]['lr']:.2e} "
              f"elapsed {elapsed:.0f} s", flush=True)
        if elapsed / (epoch + 1) * (epoch + 2) > budget_s:
            print(f"[{args.net}] stopping: the next epoch would pass the {args.minutes} min budget",
                  flush=True)
            break
    # The last epoch's weights ship (the schedule ends at 1 % of the learning rate); the best epoch by
    # validation loss is logged, but with a growing validation set the losses are not comparable.
    val_loss, dice = evaluate(net, val_p, spec)
    torch.save({"spec": spec.sidecar(), "state_dict": net.state_dict(), "seed": args.seed,
                "epochs_run": epoch + 1, "best_epoch": best[2] + 1, "data": args.data,
                "train_count": len(train_p), "validation_count": len(val_p),
                "validation_names": val_names,
                "train_seconds": time.monotonic() - t_train}, args.out)
    print(f"[{args.net}] final (epoch {epoch + 1}; lowest val_loss at epoch {best[2] + 1}): val_loss {val_loss:.4f} dice "
          + json.dumps(dict(zip(spec.class_names, [round(d, 4) for d in dice]))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
