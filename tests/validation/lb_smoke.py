"""LagrangeBench training smoke run on an sphcli export (run inside the LagrangeBench venv).

    $LB_VENV/bin/python tests/validation/lb_smoke.py DATASET [--steps 10] [--batch-size 1]

DATASET is the folder `sphcli export SWEEP --format lagrangebench -o OUT` writes inside OUT
(2D_<CASE>_<N>_<T>every<W> with train/valid/test.h5, metadata.json, force.py). Everything
goes through LagrangeBench 0.2.0's own code, as its runner (lagrangebench/runner.py) wires
it: H5Dataset for the three splits (case name inferred from the folder name, force.py
loaded by it), case_builder with the box from metadata["bounds"], a small haiku GNS, and
Trainer.train for --steps optimiser steps with one validation rollout at the last step.
No network: wandb off (WANDB_MODE=disabled), no checkpoints, no downloads (the folder
must exist, or H5Dataset would try Zenodo - refused here first).

stdout is exactly one JSON line: {"ok": true, "losses": [...], "valid": {...}, ...} or
{"ok": false, "stage": ..., "error": "Type: message"}; LagrangeBench's own prints go to
stderr. Exit 0 on success, 1 on any failure (including a non-finite loss), 2 on bad usage.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
import traceback

# Before jax / torch load: CPU only, one thread (the machine is shared), no wandb.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("WANDB_MODE", "disabled")
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                                   "intra_op_parallelism_threads=1")


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset", help="the 2D_<CASE>_<N>_<T>every<W> folder of an sphcli export")
    p.add_argument("--steps", type=int, default=10, help="optimiser steps (default 10)")
    p.add_argument("--batch-size", type=int, default=1, help="training batch size (default 1)")
    p.add_argument("--input-seq-length", type=int, default=6,
                   help="past positions per sample (LagrangeBench default 6)")
    p.add_argument("--rollout-steps", type=int, default=3,
                   help="validation rollout length, capped by the valid sequence length")
    p.add_argument("--latent", type=int, default=16, help="GNS latent size (default 16)")
    p.add_argument("--mp-steps", type=int, default=2, help="GNS message passing steps")
    p.add_argument("--lr", type=float, default=1e-3, help="initial learning rate")
    p.add_argument("--no-eval", action="store_true", help="skip the validation rollout")
    p.add_argument("--dtype", choices=["float64", "float32"], default="float64",
                   help="preprocessing dtype (LagrangeBench's runner default float64, which "
                        "turns on jax_enable_x64)")
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if not os.path.isdir(args.dataset):
        # H5Dataset would start a download from Zenodo for a missing folder
        print(json.dumps({"ok": False, "stage": "usage",
                          "error": f"{args.dataset}: not a directory"}))
        return 2
    if args.steps < 1 or args.batch_size < 1:
        print(json.dumps({"ok": False, "stage": "usage", "error": "--steps and --batch-size >= 1"}))
        return 2
    report = {"ok": False, "dataset": os.path.abspath(args.dataset), "stage": "import"}
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(sys.stderr):
            run(args, report)
        report["ok"] = True
    except Exception as e:  # noqa: BLE001 - the whole point is to report what broke
        report["error"] = f"{type(e).__name__}: {e}"
        report["traceback_tail"] = traceback.format_exc().strip().splitlines()[-6:]
        traceback.print_exc(file=sys.stderr)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(report, default=float))
    return 0 if report["ok"] else 1


def run(args, report: dict) -> None:
    import h5py
    import numpy as np
    import torch

    torch.set_num_threads(1)
    import haiku as hk
    import jax
    import jax.numpy as jnp

    if args.dtype == "float64":  # as lagrangebench/runner.py does for cfg.dtype float64
        jax.config.update("jax_enable_x64", True)

    import lagrangebench
    import lagrangebench.train.trainer as lb_trainer
    from lagrangebench import GNS, H5Dataset, Trainer, case_builder
    from lagrangebench.utils import NodeType

    report["lagrangebench"] = lagrangebench.__version__
    report["jax"] = jax.__version__
    path = os.path.normpath(os.path.abspath(args.dataset))
    isl = args.input_seq_length

    # what the files hold, read with h5py as H5Dataset reads them (for the report)
    report["stage"] = "inspect"
    splits = {}
    for split in ("train", "valid", "test"):
        with h5py.File(os.path.join(path, f"{split}.h5"), "r") as f:
            splits[split] = [{"key": k, "shape": list(f[k]["position"].shape),
                              "dtype": str(f[k]["position"].dtype),
                              "types": sorted(int(t) for t in np.unique(f[k]["particle_type"][:]))}
                             for k in f.keys()]
    report["splits"] = {s: {"trajs": len(v),
                            "particles": sorted({r["shape"][1] for r in v}),
                            "frames": sorted({r["shape"][0] for r in v}),
                            "dtypes": sorted({r["dtype"] for r in v}),
                            "types": sorted({t for r in v for t in r["types"]})}
                        for s, v in splits.items()}
    valid_frames = min(r["shape"][0] for r in splits["valid"])
    n_rollout = max(1, min(args.rollout_steps, valid_frames - isl))

    # the runner's setup_data: three H5Datasets (name inferred from the folder name)
    report["stage"] = "H5Dataset"
    data_train = H5Dataset("train", dataset_path=path, input_seq_length=isl,
                           extra_seq_length=0)  # no pushforward unrolls
    data_valid = H5Dataset("valid", dataset_path=path, input_seq_length=isl,
                           extra_seq_length=n_rollout)
    H5Dataset("test", dataset_path=path, input_seq_length=isl, extra_seq_length=n_rollout)
    metadata = data_train.metadata
    report["name"] = data_train.name
    report["has_force"] = data_train.external_force_fn is not None
    report["train_samples"] = int(data_train.num_samples)
    report["valid_samples"] = int(data_valid.num_samples)

    # the runner's case setup: box from the bounds
    report["stage"] = "case_builder"
    bounds = np.array(metadata["bounds"])
    box = bounds[:, 1] - bounds[:, 0]
    case = case_builder(box=box, metadata=metadata, input_seq_length=isl,
                        external_force_fn=data_train.external_force_fn,
                        dtype=getattr(jnp, args.dtype))
    # jax_md's neighbor_list casts the box to float32 whatever the dtype
    report["cell_grid"] = cell_grid(box, metadata["default_connectivity_radius"], np.float32)
    case = guard_reallocation(case, report)

    # the graph LagrangeBench builds for one sample against a brute-force count of pairs
    # within the connectivity radius, the minimum image along periodic axes (the cell list
    # assumes positions in [0, box))
    report["stage"] = "allocate"
    pos, ptype = data_train[0]
    key, features, target, nbrs = case.allocate(jax.random.PRNGKey(args.seed), (pos, ptype))
    n = pos.shape[0]
    edges = int((np.asarray(nbrs.idx[0]) < n).sum())
    recent = np.asarray(pos[:, isl - 1], dtype=np.float64)
    delta = recent[:, None, :] - recent[None, :, :]
    periodic = np.asarray(metadata.get("periodic_boundary_conditions", [False] * delta.shape[-1]))
    size = np.asarray(box, dtype=np.float64)
    delta -= np.where(periodic, size * np.round(delta / size), 0.0)  # the minimum image
    d2 = (delta ** 2).sum(-1)
    expected = int((d2 < metadata["default_connectivity_radius"] ** 2).sum())  # self included
    fluid = np.asarray(ptype) == NodeType.FLUID
    bound = np.asarray(features.get("bound", np.ones((n, 1))))
    receivers, senders = (np.asarray(i) for i in nbrs.idx)
    real = (receivers < n) & (senders < n)
    kinds = np.asarray(ptype)
    fluid_wall = int((real & (kinds[np.minimum(receivers, n - 1)] == NodeType.FLUID)
                      & (kinds[np.minimum(senders, n - 1)] != NodeType.FLUID)).sum())
    report["graph"] = {"particles": int(n), "edges": edges, "edges_brute_force": expected,
                       "fluid_wall_edges": fluid_wall,
                       "overflow": bool(nbrs.did_buffer_overflow),
                       "fluid_near_bounds": float((np.abs(bound[fluid]) < 1).any(1).mean())
                       if fluid.any() else 0.0}
    for name, value in target.items():
        if not np.all(np.isfinite(np.asarray(value))):
            raise FloatingPointError(f"target {name} of the first sample is not finite")

    report["stage"] = "model"

    def model_fn(x):
        return GNS(particle_dimension=metadata["dim"], latent_size=args.latent,
                   blocks_per_step=1, num_mp_steps=args.mp_steps,
                   num_particle_types=NodeType.SIZE, particle_type_embedding_size=8)(x)

    model = hk.without_apply_rng(hk.transform_with_state(model_fn))

    # record every loss the Trainer computes (its own print keeps only 5 decimals)
    losses, valid = [], {}
    report["losses"], report["valid"] = losses, valid  # partial ones too, if training fails
    update, averaged = lb_trainer._update, lb_trainer.averaged_metrics

    def recording_update(*a, **k):
        out = update(*a, **k)
        losses.append(float(out[0]))
        return out

    def recording_averaged(metrics):
        out = averaged(metrics)
        valid.update({k: float(v) for k, v in out.items()})
        return out

    report["stage"] = "Trainer"
    step_max = args.steps - 1  # Trainer.train runs steps 0..step_max
    bs = args.batch_size
    trainer = Trainer(
        model, case, data_train, data_valid,
        cfg_train={"batch_size": bs, "num_workers": 0, "noise_std": 3.0e-4,
                   "optimizer": {"lr_start": args.lr, "lr_final": args.lr * 0.1,
                                 "lr_decay_steps": 1000},
                   "pushforward": {"steps": [-1], "unrolls": [0], "probs": [1]}},
        # LagrangeBench 0.2.0's Trainer batches the training loader with
        # cfg_eval.train.batch_size (not cfg_train.batch_size), so both are set
        cfg_eval={"n_rollout_steps": n_rollout,
                  "train": {"n_trajs": -1, "batch_size": bs, "metrics": ["mse"],
                            "out_type": "none"},
                  "infer": {"batch_size": 1}},
        cfg_logging={"wandb": False, "log_steps": 1,
                     "eval_steps": 10**9 if args.no_eval or step_max == 0 else step_max},
        input_seq_length=isl, seed=args.seed)

    report["stage"] = "train"
    lb_trainer._update, lb_trainer.averaged_metrics = recording_update, recording_averaged
    try:
        trainer.train(step_max=step_max)
    finally:
        lb_trainer._update, lb_trainer.averaged_metrics = update, averaged
    report["stage"] = "check"
    if len(losses) != args.steps:
        raise RuntimeError(f"{len(losses)} losses recorded for {args.steps} steps")
    if not all(math.isfinite(x) for x in losses):
        raise FloatingPointError(f"non-finite training loss: {losses}")
    if not args.no_eval and step_max > 0 and not all(math.isfinite(v) for v in valid.values()):
        raise FloatingPointError(f"non-finite validation metrics: {valid}")


def cell_grid(box, radius, dtype) -> dict:
    """The cell grid jax_md's cell list (jax_sph.jax_md.partition) uses for the box, and
    the one its capacity estimate (count_cell_filling) re-derives from the rounded cell
    size: when they differ, the capacity is estimated on another grid and can be too
    small for the real one - LagrangeBench then reallocates the neighbour list forever."""
    import numpy as np

    b = np.asarray(box, dtype=dtype)
    cells = np.floor(b / dtype(radius))
    size = (b / cells).astype(dtype)
    recount = np.floor(b / size)
    return {"box": b.tolist(), "dtype": np.dtype(dtype).name, "cells": cells.astype(int).tolist(),
            "estimate_cells": recount.astype(int).tolist(),
            "mismatch": bool(np.any(recount != cells))}


def guard_reallocation(case, report: dict, limit: int = 3):
    """LagrangeBench's Trainer and eval_rollout reallocate the neighbour list and retry
    whenever it overflowed, with no limit: a fresh allocation that already overflows
    (see cell_grid) makes them loop forever. Fail instead after `limit` of those in a row."""
    import dataclasses

    import numpy as np

    state = {"in_a_row": 0, "allocations": 0}

    def wrap(fn, name):
        def allocate(*a, **k):
            out = fn(*a, **k)
            nbrs = out[-1]
            state["allocations"] += 1
            report["allocations"] = state["allocations"]
            if bool(np.asarray(nbrs.did_buffer_overflow).any()):
                state["in_a_row"] += 1
                if state["in_a_row"] >= limit:
                    code = int(np.asarray(nbrs.error.code))
                    raise RuntimeError(
                        f"{name}: {limit} fresh neighbour-list allocations in a row overflow at "
                        f"once (jax_md partition error code {code}: 1 neighbour list, 2 cell "
                        f"list); LagrangeBench would reallocate forever")
            else:
                state["in_a_row"] = 0
            return out
        return allocate

    return dataclasses.replace(case, allocate=wrap(case.allocate, "allocate"),
                               allocate_eval=wrap(case.allocate_eval, "allocate_eval"))


if __name__ == "__main__":
    sys.exit(main())
