// dmask features, train-midlevel, eval-midlevel: the mid-level encoders and
// their features (run by dmask-net, cli/midlevel_runs.cc).

#include <string>

#include "absl/strings/str_cat.h"
#include "cli/commands.h"
#include "midlevel/object_crop.h"  // the crop margin's default, for the help (not linked)

namespace dmask {

std::vector<NamedCommand> MidlevelCommands() {
  return {
      {"features",
       {"dmask features --dataset DIR --encoder TASK=PATH [--encoder TASK=PATH ...] --out FILE",
        "Computes the frozen mid-level features of every image of a dataset (a Pix3D root)\n"
        "once: each image cropped square around its object's box, resized, RGB in [-1, 1], run\n"
        "through each encoder (TorchScript or dmask's own; float N x 8 x 16 x 16, checked at\n"
        "load); the\n"
        "encoders' channels are concatenated in the order given (normal, reshading: the\n"
        "paper's 16 x 16 x 16). One checksummed, random-access file (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --input-size S       the encoders' input side (default: each encoder's own: an own\n"
        "                       encoder's config, 256 for TorchScript modules)\n"
        "  --margin M           crop side over the box's larger side (default " +
            absl::StrCat(ObjectCropOptions().margin) +
            ")\n"
            "  --batch N            crops per encoder call (default 16)\n"
            "  --skip-missing       leave out (and count) the samples whose image, mask or model\n"
            "                       file is missing, instead of failing\n",
        {"dataset", "encoder", "out", "annotations", "input-size", "margin", "batch"},
        {"json", "skip-missing"},
        nullptr}},
      {"train-midlevel",
       {"dmask train-midlevel --task T --dataset DIR --out PATH [--epochs N]",
        "Trains one of dmask's own mid-level encoders on a synthetic dataset's proxy targets\n"
        "(no pose labels): an encoder RGB crop -> 8 x 16 x 16 with a decoder to the task's\n"
        "image, L1 loss, Adam; keeps the encoder of the epoch with the lowest validation loss\n"
        "(a seeded 10 % of the images). Tasks: normal, reshading, depth, edges (occlusion),\n"
        "autoencoding. Writes PATH and PATH.decoder (libtorch archives) and PATH.json (config\n"
        "and loss curves); `dmask features --encoder TASK=PATH` loads it, `dmask\n"
        "eval-midlevel` measures it. Deterministic for a seed and --jobs (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --input-size S       crop side, a power of two (default 64)\n"
        "  --width W            first layer's channels, doubled at each stride (default 32)\n"
        "  --epochs N --batch N --learning-rate LR --seed S   (defaults 10, 16, 0.001, 1)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"task", "dataset", "annotations", "out", "input-size", "width", "epochs", "batch",
         "learning-rate", "seed", "jobs"},
        {"json"},
        nullptr}},
      {"eval-midlevel",
       {"dmask eval-midlevel --encoder PATH --dataset DIR [--sheet PNG] [--curves PNG] [--json]",
        "Measures one of dmask's own encoders (with the decoder trained beside it) on its proxy\n"
        "task on a dataset it was not trained on: L1 over the crop and over the object; for\n"
        "normals the angular error (mean, median, share under 11.25 / 22.5 / 30 degrees).\n"
        "Predictions are resized to --eval-size and compared with targets cropped at that size,\n"
        "so encoders of any input size compare alike (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --eval-size E        comparison side (default 128)\n"
        "  --limit N            the first N images only\n"
        "  --sheet PNG          input | prediction | target for --pictures images (default 6)\n"
        "  --curves PNG         the training's loss curves (from PATH.json)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"encoder", "dataset", "annotations", "eval-size", "limit", "sheet", "pictures", "curves",
         "jobs"},
        {"json"},
        nullptr}},
  };
}

}  // namespace dmask
