#!/usr/bin/env python3
"""Exports the published Taskonomy encoders as TorchScript files dmask loads.

dmask reads the paper's frozen mid-level encoders (ResNet-50 based, RGB
256x256 in [-1, 1] -> 8x16x16) as TorchScript modules:

    dmask features --encoder normal=normal.pt --encoder reshading=reshading.pt ...

The weights can't be downloaded on dmask's build machines, so run this once
on a machine with internet access and copy the files over:

    python3 -m pip install visualpriors torch      # the encoders' package
    python3 scripts/export_taskonomy_encoders.py --out encoders/ normal reshading

Each file is traced on the CPU with a 1x3x256x256 input, and checked to give
float32 Nx8x16x16 for a batch of two before it is written.
"""

import argparse
import os
import sys


def export(task, out_dir):
    import torch
    from visualpriors.transforms import VisualPriorRepresentation

    VisualPriorRepresentation._load_unloaded_nets([task])
    encoder = VisualPriorRepresentation.feature_task_to_net[task].cpu().eval()
    with torch.no_grad():
        traced = torch.jit.trace(encoder, torch.zeros(1, 3, 256, 256))
        check = traced(torch.rand(2, 3, 256, 256) * 2 - 1)
    if check.dtype != torch.float32 or tuple(check.shape) != (2, 8, 16, 16):
        raise SystemExit(f"{task}: the encoder gives {check.dtype} {tuple(check.shape)}, "
                         "not float32 (N, 8, 16, 16)")
    path = os.path.join(out_dir, f"{task}.pt")
    traced.save(path)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="+", help="Taskonomy tasks: normal, reshading, "
                        "depth_euclidean, edge_texture, autoencoding, ...")
    parser.add_argument("--out", default="encoders", help="folder for TASK.pt (default encoders/)")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for task in args.tasks:
        print(export(task, args.out), file=sys.stderr)


if __name__ == "__main__":
    main()
