#!/usr/bin/env python3
"""Example: what a dmask server serves, one model's D-masks, and a retrieval.

    PYTHONPATH=build/python:client/python python3 client/python/example.py \
        --server 127.0.0.1:50051 [--token-file F] [--mask object.png --category chair] [--out DIR]
"""

import argparse
import os

from dmask_client import DMaskClient


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default="127.0.0.1:50051")
    parser.add_argument("--token-file")
    parser.add_argument("--mask", help="an object mask PNG to retrieve")
    parser.add_argument("--category", default="")
    parser.add_argument("--out", help="folder for the first model's D-masks as PNG")
    args = parser.parse_args()
    token = open(args.token_file).read().strip() if args.token_file else None
    with DMaskClient(args.server, token=token) as client:
        info = client.info()
        print(f"dmask {info.version}: {info.model_count} models, "
              f"{info.grid.azimuth_bins}x{info.grid.elevation_bins} bins, "
              f"categories {', '.join(info.categories)}")
        models = list(client.list_models())
        first = models[0]
        print(f"first model: {first.id} ({first.category}, {first.triangles} triangles)")
        dmasks = client.get_dmasks(first.id, png=True)
        print(f"{len(dmasks.masks)} D-masks of {dmasks.mask_size}x{dmasks.mask_size}")
        if args.out:
            os.makedirs(args.out, exist_ok=True)
            for mask in dmasks.masks:
                name = f"azimuth_{mask.bin.azimuth}_Elevation{mask.bin.elevation}.png"
                with open(os.path.join(args.out, name), "wb") as f:
                    f.write(mask.data)
        png = open(args.mask, "rb").read() if args.mask else dmasks.masks[0].data
        result = client.retrieve(png, category=args.category, top_k=3)
        for hit in result.hits:
            print(f"{hit.score:.4f}  {hit.model_id}  azimuth bin {hit.azimuth_bin}, "
                  f"elevation bin {hit.elevation_bin}")


if __name__ == "__main__":
    main()
