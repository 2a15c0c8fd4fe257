#!/usr/bin/env bash
# The synthetic datasets the pose work uses (docs/datasets.md), each made by
# one `dmask synth` command, deterministic for its seed and resumable:
#   train     tuning catalogs (Scopia, BlendSwap-CC-0), Pix3D look, sized like
#             Pix3D S1 (7,500 train + 2,500 test images by splits/pix3d_s1_*)
#   heldout   the catalogs never tuned on (BlendSwap-CC-BY, KatorLegaz), Pix3D
#             look: pose results are reported on its model split (s2 test)
#   transfer  the held-out catalogs in the second domain (active-vision)
#   final, final-transfer  the held-out catalogs in either look with seeds no choice has seen
#             (21, 22): issue 21's figures are reported on them, nothing is chosen on them
#   transfer-look, transfer-scene, final-look, final-scene  one half of the active-vision
#             domain each (its look alone, its scene alone: --domain active-vision-look /
#             -scene), on the held-out catalogs: what of the transfer gap is the look
#             (seeds 5, 6 beside `transfer`; 23, 24 beside the final sets, reported only)
#   transfer-cameras, transfer-clutter, transfer-masks  one part of the active-vision scene each
#             (--domain active-vision-cameras / -clutter / -masks), held-out catalogs, seeds 8,
#             9, 10: which of the scene's parts costs what
#   train-scene  the tuning catalogs in the active-vision scene, seed 7, 10,000 images: for a
#             diagnostic only (bench/run_pose_bench.sh scene-trained); nothing ships from it
#   train-cameras  the tuning catalogs with the active-vision cameras (lower, farther), seed 12,
#             5,000 images: half of a normal encoder's training crops in a diagnostic
#             (bench/run_pose_bench.sh camera-encoder); nothing ships from it
#   train-more  a second draw of `train` (tuning catalogs, Pix3D look, 10,000 images), seed 13:
#             twice a normal encoder's training crops in a diagnostic (bench/run_pose_bench.sh
#             more-data); nothing ships from it
#   train-photos  `train` with photographs on half of its images' walls (36 photographs of Debian's
#             desktop backgrounds, installed by setup.sh --photos): the same images but for
#             their walls (the same masks, normals, re-shading and depth), for a normal encoder
#             trained with real photographs behind the objects (bench/run_pose_bench.sh
#             photo-walls); nothing ships from it
#   heldout-512, transfer-cameras-512, transfer-512  heldout, transfer-cameras and transfer
#             (the same seeds and options) rendered 512 pixels across instead of 256: how much of
#             the transfer gap is the synthetic images' resolution (bench/run_pose_bench.sh
#             resolution); scored only
#   spread-S  the held-out catalogs in the Pix3D look, seed S, 800 images: how much one
#             seed's draw moves the figures (bench/run_pose_bench.sh spread)
#   mix       the tuning catalogs and the real Pix3D CAD models (PIX3D_ROOT, docs/datasets.md),
#             seed 31, 12,000 images: more shapes for the normal encoder (issue 21)
#   bash scripts/make_datasets.sh [OUT_DIR] [NAME ...]   (default: out/datasets; train, heldout,
#                                                         transfer)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/datasets}"
shift || true
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(train heldout transfer)
bash scripts/setup.sh >/dev/null
catalogs=/usr/share/sweethome3d/furniture
tuning=(--library "$catalogs/Scopia.sh3f" --library "$catalogs/BlendSwap-CC-0.sh3f")
held_out=(--library "$catalogs/BlendSwap-CC-BY.sh3f" --library "$catalogs/KatorLegaz.sh3f")
# The photographs among those backgrounds (not the drawings and renderings), one file each.
wall_photos() {
  local name
  for name in BytheWater ColdRipple EveningGlow FallenLeaf Grey Kite OneStandsOut Path summer_1am; do
    echo "/usr/share/wallpapers/$name/contents/images/1920x1080.jpg"
  done
  for name in Bridge_by_Sander_Klootwijk Dragonfly_by_Bolly Picture_0B_by_freespace \
    Picture_1A_by_freespace Wine_by_Jakkub_Mede aitzgorri_by_Aitzol_Berasategi \
    analogpattern_by_Peter_Nerlich free_by_Peter_Nerlich friends_by_Aitzol_Berasategi \
    life_by_Aitzol_Berasategi picosdeeuropa_by_Aitzol_Berasategi \
    seeding_by_Clements_Engelhardt sunset_by_Aitzol_Berasategi Infinite-Sea_by_Aury88 \
    Kleiber_by_Lukas_Baubkus; do
    echo "/usr/share/backgrounds/$name.jpg"
  done
  for name in Aqua Blinds Dune FreshFlower Garden GreenMeadow LadyBird RainDrops Storm TwoWings \
    Wood YellowFlower; do
    echo "/usr/share/backgrounds/mate/nature/$name.jpg"
  done
}
for name in "${names[@]}"; do
  case "$name" in
    train) args=("${tuning[@]}" --images 10000 --seed 1) ;;
    heldout) args=("${held_out[@]}" --images 2500 --seed 2) ;;
    transfer) args=("${held_out[@]}" --images 2500 --seed 3 --domain active-vision) ;;
    final) args=("${held_out[@]}" --images 2500 --seed 21) ;;
    final-transfer) args=("${held_out[@]}" --images 2500 --seed 22 --domain active-vision) ;;
    train-scene) args=("${tuning[@]}" --images 10000 --seed 7 --domain active-vision-scene) ;;
    train-cameras) args=("${tuning[@]}" --images 5000 --seed 12 --domain active-vision-cameras) ;;
    train-more) args=("${tuning[@]}" --images 10000 --seed 13) ;;
    train-photos)
      bash scripts/setup.sh --photos >/dev/null
      args=("${tuning[@]}" --images 10000 --seed 1 --photo-walls 0.5)
      while read -r photo; do args+=(--wall-photo "$photo"); done < <(wall_photos) ;;
    heldout-512) args=("${held_out[@]}" --images 2500 --seed 2 --size 512) ;;
    transfer-cameras-512)
      args=("${held_out[@]}" --images 2500 --seed 8 --domain active-vision-cameras --size 512) ;;
    transfer-512) args=("${held_out[@]}" --images 2500 --seed 3 --domain active-vision --size 512) ;;
    transfer-look) args=("${held_out[@]}" --images 2500 --seed 5 --domain active-vision-look) ;;
    transfer-scene) args=("${held_out[@]}" --images 2500 --seed 6 --domain active-vision-scene) ;;
    transfer-cameras) args=("${held_out[@]}" --images 2500 --seed 8 --domain active-vision-cameras) ;;
    transfer-clutter) args=("${held_out[@]}" --images 2500 --seed 9 --domain active-vision-clutter) ;;
    transfer-masks) args=("${held_out[@]}" --images 2500 --seed 10 --domain active-vision-masks) ;;
    final-look) args=("${held_out[@]}" --images 2500 --seed 23 --domain active-vision-look) ;;
    final-scene) args=("${held_out[@]}" --images 2500 --seed 24 --domain active-vision-scene) ;;
    spread-[0-9]*) args=("${held_out[@]}" --images 800 --seed "${name#spread-}") ;;
    mix)
      [[ -n ${PIX3D_ROOT:-} ]] || { echo "mix needs PIX3D_ROOT: docs/datasets.md" >&2; exit 2; }
      args=("${tuning[@]}" --library "$PIX3D_ROOT" --images 12000 --seed 31) ;;
    *) echo "unknown dataset '$name' (train, heldout, transfer, final, final-transfer, train-scene, train-cameras, train-more, train-photos, heldout-512, transfer-cameras-512, transfer-512, transfer-look, transfer-scene, transfer-cameras, transfer-clutter, transfer-masks, final-look, final-scene, spread-SEED, mix)" >&2
       exit 2 ;;
  esac
  build/cli/dmask synth "${args[@]}" --out "$out/$name" --jobs "$(nproc)"
done
