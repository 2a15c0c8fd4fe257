// dmask synth: Pix3D-style synthetic datasets from the engine.

#include <algorithm>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "synth/synth.h"
#include "util/args.h"
#include "util/status.h"

namespace dmask {
namespace {

absl::Status RunSynthCommand(const Args& args) {
  SynthOptions options;
  options.libraries = args.GetAll("library");
  if (options.libraries.empty()) return UsageError("--library is required (repeatable)");
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "images"));
  options.out = args.Get("out");
  DMASK_ASSIGN_OR_RETURN(options.images, args.GetInt("images", 0, 1, 100'000'000));
  DMASK_ASSIGN_OR_RETURN(const int64_t seed, args.GetInt("seed", 1, 0, 2147483647));
  options.seed = static_cast<uint64_t>(seed);
  DMASK_ASSIGN_OR_RETURN(options.image_size, args.GetInt("size", 256, 32, 4096));
  absl::StatusOr<SynthDomain> domain = SynthDomain::Preset(args.Get("domain", "pix3d"));
  if (!domain.ok()) return UsageError(domain.status().message());
  options.domain = *std::move(domain);
  DMASK_ASSIGN_OR_RETURN(options.domain.max_occluders,
                         args.GetInt("max-occluders", options.domain.max_occluders, 0, 8));
  options.domain.min_occluders =
      std::min(options.domain.min_occluders, options.domain.max_occluders);
  DMASK_ASSIGN_OR_RETURN(options.domain.truncation,
                         args.GetDouble("truncation", options.domain.truncation, 0, 1));
  if (args.Has("category")) options.categories = args.GetAll("category");
  options.camera_prior = args.Get("camera-prior", "");
  options.uniform_pose = args.Has("uniform-pose");
  options.square = args.Has("square");
  DMASK_ASSIGN_OR_RETURN(options.supersampling, args.GetInt("supersampling", 2, 1, 8));
  DMASK_ASSIGN_OR_RETURN(options.test_images, args.GetDouble("test-images", 0.25, 0, 1));
  DMASK_ASSIGN_OR_RETURN(options.test_models, args.GetDouble("test-models", 0.25, 0, 1));
  DMASK_ASSIGN_OR_RETURN(options.jobs, args.GetInt("jobs", 0, 0, 1024));
  DMASK_ASSIGN_OR_RETURN(options.library.import, ImportOptions(args));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const SynthSummary summary, RunSynth(options));
  if (args.Has("json")) {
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
       {"dmask synth --library L [--library L ...] --out DIR --images N [--seed S] [--json]",
        "Renders a Pix3D-style dataset: photographs of one target model of a Pix3D category\n"
        "in a simple room with other furniture, lights and shadows, from cameras drawn from\n"
        "real Pix3D cameras, with visible / amodal / predicted masks, normals, re-shading,\n"
        "depth, pix3d.json and Mesh R-CNN splits by image (s1) and by model (s2); see\n"
        "docs/datasets.md. The same seed and options give the same dataset for any --jobs;\n"
        "rerun the same command after an interruption to finish it (or with more --images\n"
        "to extend it).\n"
        "  --library L          .sh3f catalog, Pix3D root or mesh folder (repeatable)\n"
        "  --size S             larger image side in pixels (default 256); the aspect ratio\n"
        "                       comes with the camera, from real Pix3D images\n"
        "  --square             square images (S x S) instead\n"
        "  --domain D           pix3d (default) or active-vision: a second look (darker,\n"
        "                       harsher light, lower and farther cameras, more clutter)\n"
        "  --max-occluders N    other models in the room, up to N (default 3)\n"
        "  --truncation P       chance that the border cuts the target (default 0.15)\n"
        "  --category C         targets of this Pix3D category only (repeatable)\n"
        "  --camera-prior TSV   cameras from `dmask dataset stats --cameras-out` (default:\n"
        "                       the built-in table of Pix3D S1 test)\n"
        "  --uniform-pose       azimuth uniform in [0, 360), elevation in [0, 60)\n"
        "  --supersampling N    N x N colour samples per pixel (default 2)\n"
        "  --test-images F      s1: share of images in test (default 0.25)\n"
        "  --test-models F      s2: share of each category's models held out (default 0.25)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"library", "out", "images", "seed", "size", "domain", "max-occluders", "truncation",
         "category", "camera-prior", "supersampling", "test-images", "test-models", "jobs",
         "max-triangles", "import-timeout"},
        {"uniform-pose", "square", "json"},
        RunSynthCommand}},
  };
}

}  // namespace dmask
