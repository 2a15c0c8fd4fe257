// dmask synth: Pix3D-style synthetic datasets from the engine.

#include <algorithm>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "synth/synth.h"
#include "util/args.h"
#include "util/flags.h"
#include "util/status.h"

namespace dmask {
namespace {

struct SynthState {
  SynthOptions options;
  bool json = false;
};

void BindSynth(Flags* flags, SynthState* state) {
  SynthOptions& options = state->options;
  flags
      ->Repeated("library", &options.libraries, "L",
                 ".sh3f catalog, Pix3D root or mesh folder (repeatable)")
      .Required()
      .String("out", &options.out, "DIR", "the dataset's folder")
      .Required()
      .Int64("images", &options.images, 1, 100'000'000, "images in the dataset")
      .Required()
      .Default("");
  BindSeed(flags, &options.seed, "the seed of every draw");
  flags
      ->Int("size", &options.image_size, 32, 4096,
            "larger image side in pixels; the aspect ratio comes with the camera, from real "
            "Pix3D images")
      .Metavar("S")
      .Switch("square", &options.square, "square images (S x S) instead");
  BindDomain(flags, &options.domain,
             "pix3d or active-vision: a second look (darker, harsher light, lower and farther "
             "cameras, more clutter); active-vision-look or active-vision-scene: one half of "
             "it (light, walls, camera effects; cameras, clutter, truncation, masks); "
             "active-vision-cameras, -clutter or -masks: one part of the scene");
  // After --domain, whose preset they change.
  flags
      ->Int("max-occluders", &options.domain.max_occluders, 0, 8,
            "other models in the room, up to N")
      .Double("truncation", &options.domain.truncation, 0, 1,
              "chance that the border cuts the target")
      .Metavar("P")
      .Repeated("category", &options.categories, "C",
                "targets of this Pix3D category only (repeatable)")
      .String("camera-prior", &options.camera_prior, "TSV",
              "cameras from `dmask dataset stats --cameras-out`")
      .Default("the built-in table of Pix3D S1 test")
      .Switch("uniform-pose", &options.uniform_pose,
              "azimuth uniform in [0, 360), elevation in [0, 60)")
      .Int("supersampling", &options.supersampling, 1, 8, "N x N colour samples per pixel")
      .Double("test-images", &options.test_images, 0, 1, "s1: share of images in test")
      .Metavar("F")
      .Double("test-models", &options.test_models, 0, 1,
              "s2: share of each category's models held out")
      .Metavar("F")
      .Repeated("wall-photo", &options.wall_photos, "FILE",
                "a photograph (JPEG or PNG) some walls show (repeatable); the rest of each "
                "image stays as without")
      .Double("photo-walls", &options.photo_walls, 0, 1,
              "with --wall-photo: chance that an image's walls show one")
      .Metavar("P");
  BindJobs(flags, &options.jobs, "threads");
  BindImport(flags, "skip", &options.library.import);
  flags->Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunSynthCommand(const Args& args, SynthState& state) {
  SynthOptions& options = state.options;
  options.domain.min_occluders =
      std::min(options.domain.min_occluders, options.domain.max_occluders);
  DMASK_RETURN_IF_ERROR(CheckedOptions(options.library.import));
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const SynthSummary summary, RunSynth(options));
  if (state.json) {
    PrintJson({{"out", options.out},
               {"images", summary.images},
               {"rendered", summary.rendered},
               {"per_category", summary.per_category},
               {"models", summary.models},
               {"unusable_models", summary.unusable_models},
               {"seconds", summary.seconds}});
  } else {
    std::cout << "dataset " << options.out << ": " << summary.images << " images ("
              << summary.rendered << " rendered now, " << summary.images - summary.rendered
              << " already there) from " << summary.models << " models in "
              << absl::StrFormat("%.1f", summary.seconds) << " s\n";
    for (const auto& [category, count] : summary.per_category) {
      std::cout << "  " << category << ": " << count << "\n";
    }
    for (const std::string& reason : summary.unusable_models) {
      std::cout << "  left out: " << reason << "\n";
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedCommand> SynthCommands() {
  return {
      {"synth",
       BoundCommand<SynthState>(
           "dmask synth --library L [--library L ...] --out DIR --images N [--seed S] [--json]",
           "Renders a Pix3D-style dataset: photographs of one target model of a Pix3D category\n"
           "in a simple room with other furniture, lights and shadows, from cameras drawn from\n"
           "real Pix3D cameras, with visible / amodal / predicted masks, normals, re-shading,\n"
           "depth, pix3d.json and Mesh R-CNN splits by image (s1) and by model (s2); see\n"
           "docs/datasets.md. The same seed and options give the same dataset for any --jobs;\n"
           "rerun the same command after an interruption to finish it (or with more --images\n"
           "to extend it).\n",
           BindSynth, RunSynthCommand)},
  };
}

}  // namespace dmask
