#!/usr/bin/env bash
# The pose model's figures (bench/RESULTS.md, "Two-stage pose"), 2 threads throughout.
# Train on the default training dataset's s2 train split (tuning catalogs), choose on its s2
# test split, report on the held-out dataset's s2 test split (catalogs never tuned on):
#   bash bench/run_pose_bench.sh main       features, D-mask caches, stage 1 and stage 2
#                                           (compact), the baselines (generic autoencoder
#                                           features, scratch RGB), every method evaluated
#   bash bench/run_pose_bench.sh lowdata    every model at 10 / 25 / 50 / 100 % of the
#                                           training split, with a plot
#   bash bench/run_pose_bench.sh transfer   the main models, no fine-tuning, on the transfer
#                                           dataset (held-out catalogs, active-vision domain)
#   bash bench/run_pose_bench.sh baselines  only the baselines' stage 1 (generic, scratch RGB),
#                                           as main trains them
#   bash bench/run_pose_bench.sh walk DIR   the shipped model (models/pose) and the baselines, no
#                                           fine-tuning, on a labelled multi-view dataset
#                                           (bench/run_labelling_bench.sh transfer makes it)
#   bash bench/run_pose_bench.sh final [NAME POSE_DIR ENCODER_DIR]  the shipped model (or
#                                           another, as NAME) and the baselines, no fine-tuning,
#                                           on the final and final-transfer datasets (issue 21's
#                                           figures; scripts/make_datasets.sh; the baselines
#                                           come from `baselines`)
#   bash bench/run_pose_bench.sh ablation   the paper's choice of mid-level features: stage 1 on
#                                           normal, normal + edges / depth / re-shading, and all
#                                           four, seeds 1 2 3, on the report split (needs
#                                           models/midlevel/edges.pt: scripts/train_encoders.sh)
#   bash bench/run_pose_bench.sh grids      stage 1, stage 2 and retrieval with 5 × 3 and
#                                           13 × 7 bins (caches of those grids)
#   bash bench/run_pose_bench.sh seeds [S...]  stage 1 mid-level and scratch RGB at every
#                                           fraction with more seeds (default 2 3)
#   bash bench/run_pose_bench.sh paper      the paper variant (32.7 M weights a stage: about
#                                           2 / 6 min an epoch here with OpenBLAS); rerun to
#                                           resume
#   bash bench/run_pose_bench.sh candidate NAME DIR TASK...  stage 1 on the features of the
#                                           encoders DIR/TASK.pt, seeds 1 2 3, scored on the
#                                           tuning split only (choosing encoders, issue 21;
#                                           NAME=shipped with DIR=models/midlevel is the reference)
#   bash bench/run_pose_bench.sh catalog-out NAME TASK[:OPTION=VALUE...]...  encoders (e.g.
#                                           normal:blocks=2:object-weight=5 adds --blocks 2
#                                           --object-weight 5 to the recipe's command, a bare
#                                           OPTION a switch: normal:mirror adds --mirror;
#                                           dataset=DIR trains on DIR's images outside Blend Swap
#                                           CC-0 instead) and stage 1
#                                           trained on the train dataset's Scopia images, stage 1
#                                           scored on its Blend Swap CC-0 images (seeds 1 2 3):
#                                           choosing across catalogs (issue 21);
#                                           MASK_SIDE=S: stage 1 also reads the object's mask
#                                           (--mask-side S; 32 ships), its models tagged maskS
#   bash bench/run_pose_bench.sh final-lowdata [MASK_SIDE [mirror]]  stage 1 mid-level (shipped
#                                           encoders), generic (autoencoder trained as normal is) and
#                                           scratch RGB (without and with two blocks) at 10 /
#                                           25 / 50 / 100 %, seeds 1 2 3,
#                                           scored on `final`; with MASK_SIDE each stage 1 also
#                                           reads the object's mask (--mask-side); with
#                                           mirror, each is trained and scored mirrored, as the
#                                           shipped one
#   bash bench/run_pose_bench.sh mirror     the shipped model with and without test-time
#                                           mirroring (dmask features --mirror, dmask eval
#                                           --mirror-features), every image of heldout (where
#                                           it was chosen), final and final-transfer
#   bash bench/run_pose_bench.sh augment    mirror augmentation: stage 1 (mask at 32, as shipped)
#                                           trained on the crops and their mirrors (dmask train
#                                           --mirror-features), seeds 1 2 3, beside the plain ones
#                                           (final-lowdata's 100 % runs), scored on every image of
#                                           heldout with and without test-time mirroring
#   bash bench/run_pose_bench.sh spread [MODEL [SEED...]]  a pose model (default models/pose)
#                                           served (mirrored), stage 1 alone, on 800-image
#                                           final-like datasets of other seeds (default 41..47):
#                                           how far one seed's draw moves the figures
#   bash bench/run_pose_bench.sh looks [choice|final|scene [MODEL]]  a pose model (default
#                                           models/pose) served on the Pix3D look, the
#                                           active-vision look alone, its scene alone and the
#                                           whole domain (choice: heldout, transfer-look,
#                                           transfer-scene, transfer; final: final, final-look,
#                                           final-scene, final-transfer; scene: heldout, each
#                                           part of the scene alone, the scene), gaps to the first
#   bash bench/run_pose_bench.sh pairs      stage 1 by the shipped recipe on normal + re-shading
#                                           (shipped) and normal + depth, seeds 1 2 3, on
#                                           every image of heldout
#   bash bench/run_pose_bench.sh transfer-baselines  the 100 % stage 1s of final-lowdata 32
#                                           mirror (mid-level, generic, scratch RGB), no
#                                           fine-tuning, on final-look and final-transfer
#   bash bench/run_pose_bench.sh scene-trained  a diagnostic: stage 1 by the shipped recipe
#                                           trained on the tuning catalogs in the active-vision
#                                           scene (train-scene), then `looks choice` with it
#   bash bench/run_pose_bench.sh camera-encoder  a diagnostic: a normal encoder trained on
#                                           crops half of the active-vision cameras
#                                           (train-cameras), stage 1 on it and on the shipped
#                                           encoders, seeds 1 2 3, on the choice sets
#   bash bench/run_pose_bench.sh wide-encoder [WIDTH]  a diagnostic: the normal encoder by
#                                           the shipped recipe WIDTH channels wide (default 48;
#                                           32 ships), stage 1 on it and on the shipped
#                                           encoders, seeds 1 2 3, on the choice sets
#   bash bench/run_pose_bench.sh more-data  a diagnostic: the normal encoder by the shipped
#                                           recipe on twice its crops (train and train-more),
#                                           15 epochs (equal steps) and 30 (equal epochs), and on
#                                           half its crops, stage 1 on each and on the shipped
#                                           encoders, seeds 1 2 3, on the choice sets
#   bash bench/run_pose_bench.sh photo-walls  a diagnostic: the normal encoder by the shipped
#                                           recipe on train-photos (train with photographs on
#                                           half its walls), stage 1 on it and on the shipped
#                                           encoders, seeds 1 2 3, on the choice sets
#   bash bench/run_pose_bench.sh resolution  the shipped model served on heldout,
#                                           transfer-cameras and transfer as made (256 pixels
#                                           across) and at 512 (the -512 sets: the same scenes),
#                                           on every image and per crop side in the photograph
#   bash bench/run_pose_bench.sh oracle-transfer  stage 1 on perfect proxy maps (the true
#                                           normals and re-shading), seeds 1 2 3, on heldout,
#                                           the scene's parts, the scene, the whole domain and
#                                           the final sets: the gaps perfect encoders would leave
#   bash bench/run_pose_bench.sh summary    the tables (Markdown) from what has run
# Each step is skipped when its output exists, so an interrupted run goes on where it stopped.
# Datasets: scripts/make_datasets.sh train heldout into bench/out/synth/datasets.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-main}"
bash scripts/setup.sh >/dev/null
data=bench/out/synth/datasets
out=bench/out/pose
dmask=build/cli/dmask
source scripts/encoder_recipe.sh  # encoder_options: the base of every encoder's command
mkdir -p "$out/eval"
bash scripts/make_datasets.sh "$data" train heldout >/dev/null

sets=(train heldout)
grid=""  # a bin grid other than 9 × 5: caches are $set.$grid.dmask
cache_of() { echo "$out/$1${grid:+.$grid}.dmask"; }

encoder_dir=models/midlevel  # where features() finds TASK.pt
feature_options=()           # more options of features()' command (--mirror)

newer_than() {  # FILE DEP...: FILE exists and is newer than each DEP (else it is made again)
  local file=$1 dep
  shift
  [[ -f "$file" ]] || return 1
  for dep in "$@"; do [[ "$file" -nt "$dep" ]] || return 1; done
}

features() {  # NAME ENCODER...: features of every set
  local name=$1
  shift
  local encoders=() files=()
  for task in "$@"; do
    encoders+=(--encoder "$task=$encoder_dir/$task.pt")
    files+=("$encoder_dir/$task.pt")
  done
  for set in "${sets[@]}"; do
    newer_than "$out/$set.$name.features" "${files[@]}" ||
      $dmask features --dataset "$data/$set" "${encoders[@]}" "${feature_options[@]}" \
        --out "$out/$set.$name.features" --json >/dev/null
  done
}

train_split=$data/train/splits/pix3d_s2_train.json  # what stage1() trains on
# The stage 1s final-lowdata compares (STEM:FEATURES), which transfer-baselines scores again.
lowdata_runs=(midlevel:midlevel generic:generic-recipe scratch:rgb scratch-b2:rgb)

train_encoder() {  # PATH TASK [train-midlevel options]: the recipe's command, unless PATH is done
  local path=$1 task=$2
  shift 2
  # PATH.json comes last: a killed training is run again and resumes from its checkpoint.
  [[ -f "$path.json" ]] ||
    /usr/bin/time -f '%e s, %M KiB peak' -o "${path%.pt}.time" \
      $dmask train-midlevel --task "$task" --out "$path" "${encoder_options[@]}" "$@" \
      --json >"${path%.pt}.train.json"
}

catalog_records() {  # PIX3D_JSON OUT keep|drop CATALOG: the records of one catalog, or the others
  [[ -f "$2" ]] || /usr/bin/python3 - "$@" <<'PY'
import json, sys
records, out, mode, catalog = json.load(open(sys.argv[1])), sys.argv[2], sys.argv[3], sys.argv[4]
json.dump([r for r in records if (r["source_model"].split("#")[0] == catalog) == (mode == "keep")],
          open(out, "w"))
PY
}

stage1() {  # MODEL FEATURES FRACTION [train options]
  local model=$1 feature_set=$2 fraction=$3
  shift 3
  local input=(--features "$out/train.$feature_set.features")
  [[ "$feature_set" == rgb ]] && input=(--input rgb)
  [[ -f "$out/$model/stage1.json" ]] ||
    /usr/bin/time -f '%e s, %M KiB peak' -o "$out/$model.stage1.time" \
      $dmask train --stage 1 --dataset "$data/train" --annotations "$train_split" "${input[@]}" \
      --fraction "$fraction" --out "$out/$model" --jobs 2 --json "$@" >"$out/$model.stage1.json"
}

score_stage1() {  # MODEL FEATURES SET ANNOTATIONS TAG [eval options]: stage 1 alone,
  local input=(--features "$out/$3.$2.features")  # eval/MODEL.TAG.json
  [[ "$2" == rgb ]] && input=()
  [[ -f "$out/eval/$1.$5.json" ]] ||
    $dmask eval --dataset "$data/$3" --annotations "$4" "${input[@]}" --model "$out/$1" --jobs 2 \
      "${@:6}" --json >"$out/eval/$1.$5.json"
}

mirror_options() {  # FEATURES SET: how a stage 1 on FEATURES mirrors on SET (printed): RGB
  if [[ $1 == rgb ]]; then     # flips its crops, features read SET's features of mirrored crops
    echo --mirror
  else
    echo --mirror-features "$out/$2.$1-mirror.features"
  fi
}

shipped_recipe() {  # MODEL FEATURES SEED SET...: stage 1 by the shipped recipe (mask at 32,
  local model=$1 feature_set=$2 seed=$3 set  # trained on train's crops and their mirrors) on
  shift 3                                    # FEATURES, scored mirrored on every image of each SET
  stage1 "$model" "$feature_set" 1 --seed "$seed" --mask-side 32 \
    --mirror-features "$out/train.$feature_set-mirror.features"
  for set in "$@"; do
    score_stage1 "$model" "$feature_set" "$set" "$data/$set/pix3d.json" "$set" \
      --mirror-features "$out/$set.$feature_set-mirror.features"
  done
}

stage2() {  # MODEL FEATURES [train options]
  local model=$1 feature_set=$2
  shift 2
  [[ -f "$out/$model/stage2.json" ]] ||
    /usr/bin/time -f '%e s, %M KiB peak' -o "$out/$model.stage2.time" \
      $dmask train --stage 2 --dataset "$data/train" \
      --annotations "$data/train/splits/pix3d_s2_train.json" \
      --features "$out/train.$feature_set.features" --cache "$(cache_of train)" \
      --out "$out/$model" --jobs 2 --json "$@" >"$out/$model.stage2.json"
}

encoder_table() {  # SET... -- FEATURES:LABEL...: the pairs-FEATURES-seed{1,2,3} stage 1s' azimuth
  local sets=()  # on each SET (Markdown), gaps to the first SET
  while [[ $1 != -- ]]; do sets+=("$1"); shift; done
  shift
  /usr/bin/python3 - "$out/eval" "${#sets[@]}" "${sets[@]}" "$@" <<'PY'
import json, statistics, sys
folder, count = sys.argv[1], int(sys.argv[2])
sets, rows = sys.argv[3:3 + count], [r.split(":", 1) for r in sys.argv[3 + count:]]
print("| stage 1, shipped recipe, mirrored (azimuth: seed 1 / 2 / 3; mean) | " +
      " | ".join(f"`{s}`" for s in sets) + " |")
print("|---" * (len(sets) + 1) + "|")
for features, label in rows:
    cells, base = [], None
    for s in sets:
        values = [100 * json.load(open(f"{folder}/pairs-{features}-seed{seed}.{s}.json"))
                  ["stage1"]["azimuth"] for seed in (1, 2, 3)]
        mean = statistics.mean(values)
        base = mean if base is None else base
        gap = "" if s == sets[0] else f" ({mean - base:+.1f})"
        cells.append(" / ".join(f"{v:.2f}" for v in values) + f"; {mean:.2f}{gap}")
    print(f"| {label} | " + " | ".join(cells) + " |")
PY
}

# The sets a normal encoder is chosen on: the Pix3D scene, the active-vision cameras, scene and
# whole domain (held-out catalogs).
encoder_choice=(heldout transfer-cameras transfer-scene transfer)

# DIR/normal.pt, beside the shipped re-shading, as features NAME against the shipped encoders:
# stage 1 by the shipped recipe on each, seeds 1 2 3, scored on encoder_choice, then the table.
against_shipped_normals() {  # DIR NAME LABEL
  local dir=$1 name=$2 label=$3 file seed features
  for file in reshading.pt reshading.pt.json; do
    ln -sfn "$(realpath "models/midlevel/$file")" "$dir/$file"
  done
  sets=(train "${encoder_choice[@]}")
  both_views midlevel normal reshading  # the shipped encoders' (the pairs mode's, for train)
  encoder_dir=$dir
  both_views "$name" normal reshading
  encoder_dir=models/midlevel
  for seed in 1 2 3; do
    for features in midlevel "$name"; do
      shipped_recipe "pairs-$features-seed$seed" "$features" "$seed" "${encoder_choice[@]}"
    done
  done
  encoder_table "${encoder_choice[@]}" -- "midlevel:shipped encoders" "$name:$label"
}

# DATASET:STEP... as one Pix3D root at ROOT: every STEP-th record of each dataset's s1 train
# split, its paths under the dataset's folder (ROOT/DATASET links to it), in ROOT/pix3d.json.
s1_train_root() {  # ROOT DATASET:STEP...
  local root=$1 part
  shift
  mkdir -p "$root"
  for part in "$@"; do ln -sfn "$(realpath "$data/${part%:*}")" "$root/${part%:*}"; done
  [[ -f "$root/pix3d.json" ]] || /usr/bin/python3 - "$data" "$root/pix3d.json" "$@" <<'PY'
import json, sys
data, out = sys.argv[1], sys.argv[2]
paths = ("img", "mask", "amodal_mask", "predicted_mask", "normal", "reshading", "depth", "model")
merged = []
for name, step in (part.rsplit(":", 1) for part in sys.argv[3:]):
    split = json.load(open(f"{data}/{name}/splits/pix3d_s1_train.json"))
    images = {image["file_name"] for image in split["images"]}
    records = [r for r in json.load(open(f"{data}/{name}/pix3d.json")) if r["img"] in images]
    for record in records[::int(step)]:
        merged.append({k: f"{name}/{v}" if k in paths else v for k, v in record.items()})
json.dump(merged, open(out, "w"))
PY
}

evaluate() {  # MODEL FEATURES: on train's s2 test (tuning) and heldout's s2 test (report)
  local model=$1 feature_set=$2
  for set in train heldout; do
    local input=(--features "$out/$set.$feature_set.features")
    [[ "$feature_set" == rgb ]] && input=()
    local cache=()
    [[ "$feature_set" == rgb ]] || cache=(--cache "$(cache_of "$set")")
    [[ -f "$out/eval/$model.$set.json" ]] ||
      $dmask eval --dataset "$data/$set" --annotations "$data/$set/splits/pix3d_s2_test.json" \
        "${input[@]}" "${cache[@]}" --model "$out/$model" --jobs 2 --json \
        >"$out/eval/$model.$set.json"
  done
}

caches() {  # [grid options]
  for set in "${sets[@]}"; do
    [[ -f "$(cache_of "$set")" ]] ||
      $dmask precompute "$data/$set" --cache "$(cache_of "$set")" "$@" --json \
        >"$out/$set${grid:+.$grid}.precompute.json"
  done
}

both_views() {  # NAME ENCODER...: features() of every set's crops as NAME, and of their mirrors
  local name=$1    # as NAME-mirror (both_views midlevel normal reshading: the shipped encoders')
  shift
  features "$name" "$@"
  feature_options=(--mirror)
  features "$name-mirror" "$@"
  feature_options=()
}

eval_both_views() {  # SET NAME MODEL [eval options]: SET scored by MODEL plain and with test-time
  local set=$1 name=$2 model=$3 view  # mirroring, into eval/NAME.json with VIEW in NAME read as
  shift 3                             # plain, then mirrored; again when MODEL or a feature file
  local features="$out/$set.midlevel.features"  # is newer than it
  for view in plain mirrored; do
    local mirror=() file="$out/eval/${name/VIEW/$view}.json"
    [[ $view == mirrored ]] && mirror=(--mirror-features "$out/$set.midlevel-mirror.features")
    newer_than "$file" "$model/stage1.pt" "$features" "${mirror[@]:1}" ||
      $dmask eval --dataset "$data/$set" --features "$features" "${mirror[@]}" --model "$model" \
        "$@" --jobs 2 --json >"$file"
  done
}

# A pose model (default: the shipped models/pose on models/midlevel's normal + re-shading
# features, as "midlevel") and the baselines' stage 1, no fine-tuning, on every image of
# ${sets[0]}: eval/{NAME,generic,scratch}.TAG.json.
shipped_and_baselines() {  # TAG [NAME POSE_DIR ENCODER_DIR]
  local tag=$1 name=${2:-midlevel} pose=${3:-models/pose}
  encoder_dir=${4:-models/midlevel}
  caches
  features "$name" normal reshading
  encoder_dir=models/midlevel
  features generic autoencoding
  for model in "$name:$name:$pose" generic:generic:$out/generic scratch:rgb:$out/scratch; do
    IFS=: read -r run feature_set folder <<<"$model"
    input=(--features "$out/${sets[0]}.$feature_set.features" --cache "$(cache_of "${sets[0]}")")
    [[ "$feature_set" == rgb ]] && input=()
    [[ -f "$out/eval/$run.$tag.json" ]] ||
      $dmask eval --dataset "$data/${sets[0]}" "${input[@]}" --model "$folder" --jobs 2 --json \
        >"$out/eval/$run.$tag.json"
  done
}

case "$mode" in
  main)
    caches
    features midlevel normal reshading
    features generic autoencoding
    stage1 midlevel midlevel 1
    stage2 midlevel midlevel
    evaluate midlevel midlevel
    $dmask eval --dataset "$data/heldout" --annotations "$data/heldout/splits/pix3d_s2_test.json" \
      --features "$out/heldout.midlevel.features" --cache "$out/heldout.dmask" \
      --model "$out/midlevel" --cad annotated --confusion "$out/confusion" --jobs 2 --json \
      >"$out/eval/midlevel.heldout.annotated.json"
    [[ -f "$out/eval/midlevel.heldout.refined.json" ]] ||
      $dmask eval --dataset "$data/heldout" --annotations "$data/heldout/splits/pix3d_s2_test.json" \
        --features "$out/heldout.midlevel.features" --cache "$out/heldout.dmask" \
        --model "$out/midlevel" --refine --jobs 2 --json >"$out/eval/midlevel.heldout.refined.json"
    stage1 generic generic 1 --channels 8
    evaluate generic generic
    stage1 scratch rgb 1
    evaluate scratch rgb
    ;;
  lowdata)
    for fraction in 0.1 0.25 0.5; do
      stage1 "midlevel-$fraction" midlevel "$fraction"
      stage2 "midlevel-$fraction" midlevel
      evaluate "midlevel-$fraction" midlevel
      stage1 "generic-$fraction" generic "$fraction" --channels 8
      evaluate "generic-$fraction" generic
      stage1 "scratch-$fraction" rgb "$fraction"
      evaluate "scratch-$fraction" rgb
    done
    /usr/bin/python3 bench/pose_summary.py "$out" --series >"$out/lowdata.series.json"
    $dmask plot --series "$out/lowdata.series.json" --out docs/images/pose_lowdata.png \
      --title "Mean azimuth accuracy, held-out models (heldout s2 test)" \
      --x-label "share of the training split (%)" --y-label "mean azimuth accuracy (%)"
    ;;
  transfer)
    bash scripts/make_datasets.sh "$data" transfer >/dev/null
    sets=(transfer)
    caches
    features midlevel normal reshading
    features generic autoencoding
    for model in midlevel:midlevel generic:generic scratch:rgb; do
      name=${model%%:*} feature_set=${model##*:}
      input=(--features "$out/transfer.$feature_set.features" --cache "$out/transfer.dmask")
      [[ "$feature_set" == rgb ]] && input=()
      [[ -f "$out/eval/$name.transfer.json" ]] ||
        $dmask eval --dataset "$data/transfer" "${input[@]}" --model "$out/$name" --jobs 2 \
          --json >"$out/eval/$name.transfer.json"
    done
    ;;
  baselines)
    sets=(train)
    features generic autoencoding
    stage1 generic generic 1 --channels 8
    stage1 scratch rgb 1
    ;;
  ablation)
    features normal normal
    features normal-edges normal edges
    features normal-depth normal depth
    features midlevel normal reshading
    features all4 normal edges depth reshading
    for seed in 1 2 3; do
      # Each encoder gives 8 feature channels.
      for run in normal:8 normal-edges:16 normal-depth:16 midlevel:16 all4:32; do
        feature_set=${run%%:*} channels=${run##*:}
        model="ablation-$feature_set-seed$seed"
        stage1 "$model" "$feature_set" 1 --seed "$seed" --channels "$channels"
        score_stage1 "$model" "$feature_set" heldout "$data/heldout/splits/pix3d_s2_test.json" \
          heldout
      done
    done
    ;;
  candidate)
    name=$2 encoder_dir=$3 tasks=("${@:4}") sets=(train)
    features "$name" "${tasks[@]}"
    for seed in 1 2 3; do
      model="candidate-$name-seed$seed"
      stage1 "$model" "$name" 1 --seed "$seed" --channels $((8 * ${#tasks[@]}))
      score_stage1 "$model" "$name" train "$data/train/splits/pix3d_s2_test.json" train
    done
    ;;
  catalog-out)
    # NAME TASK[:OPTION=VALUE...]...: encoders (the recipe's command, each OPTION=VALUE added as
    # --OPTION VALUE; dataset=DIR: DIR's images outside Blend Swap CC-0) and stage 1
    # (seeds 1 2 3) trained on the train dataset's Scopia images, scored on its Blend Swap CC-0
    # images: a choice split that crosses catalogs, as the held-out catalogs do.
    name=$2 specs=("${@:3}") split=$out/catalog-out sets=(train)
    mkdir -p "$split/$name"
    catalog_records "$data/train/pix3d.json" "$split/scopia.json" keep Scopia
    catalog_records "$data/train/pix3d.json" "$split/blendswap.json" keep "Blend Swap CC-0"
    tasks=()
    for spec in "${specs[@]}"; do
      IFS=: read -r -a fields <<<"$spec"
      task=${fields[0]} options=()
      images=(--dataset "$data/train" --annotations "$split/scopia.json")
      for field in "${fields[@]:1}"; do
        key=${field%%=*} value=${field#*=}
        if [[ $field != *=* ]]; then  # a switch: mirror adds --mirror
          options+=("--$field")
        elif [[ $key == dataset ]]; then  # another dataset's images, Blend Swap CC-0's left out
          catalog_records "$value/pix3d.json" "$split/$name/$task.images.json" drop \
            "Blend Swap CC-0"
          images=(--dataset "$value" --annotations "$split/$name/$task.images.json")
        else
          options+=("--$key" "$value")
        fi
      done
      tasks+=("$task")
      train_encoder "$split/$name/$task.pt" "$task" "${images[@]}" "${options[@]}"
    done
    encoder_dir=$split/$name train_split=$split/scopia.json
    features "catalog-out-$name" "${tasks[@]}"
    mask_side=${MASK_SIDE:-0} tag=""
    ((mask_side)) && tag="mask$mask_side-"
    for seed in 1 2 3; do
      model="catalog-out-$tag$name-seed$seed"
      stage1 "$model" "catalog-out-$name" 1 --seed "$seed" --channels $((8 * ${#tasks[@]})) \
        --mask-side "$mask_side"
      score_stage1 "$model" "catalog-out-$name" train "$split/blendswap.json" blendswap
    done
    ;;
  final-lowdata)  # [MASK_SIDE [mirror]]
    # Stage 1 on mid-level features (the shipped encoders), on generic ones (an autoencoder with
    # the shipped normal encoder's two blocks, the recipe's command otherwise) and on RGB from
    # scratch (its encoder without blocks, and with the normal encoder's two: scratch-b2), at
    # every fraction, seeds 1 2 3, trained as main trains them and scored on every
    # image of `final` (issue 21: mid-level ahead at every fraction and for every seed). With
    # MASK_SIDE, every stage 1 also reads the object's mask (--mask-side, as the shipped one);
    # with `mirror`, every stage 1 is trained with mirror augmentation and scored with test-time
    # mirroring, as the shipped one (features of mirrored crops; rgb flips its crops).
    mask_side=${2:-0} mirror=${3:-} tag=""
    [[ -z $mirror || $mirror == mirror ]] || { echo "final-lowdata: 'mirror' or nothing" >&2; exit 2; }
    ((mask_side)) && tag="mask$mask_side-"
    [[ -n $mirror ]] && tag="${tag}mirror-"
    bash scripts/make_datasets.sh "$data" final >/dev/null
    # The generic encoder is trained as the shipped normal encoder is (its blocks and epochs),
    # so that the two compare alike. Before 2026-12-22 both had 10 epochs (generic-b2).
    generic_dir=$out/generic-recipe
    mkdir -p "$generic_dir"
    read -r -a normal_options <<<"$(shipped_options normal)"
    train_encoder "$generic_dir/autoencoding.pt" autoencoding --dataset "$data/train" \
      --annotations "$data/train/splits/pix3d_s1_train.json" "${normal_options[@]}"
    sets=(train final)
    features midlevel normal reshading
    encoder_dir=$generic_dir
    features generic-recipe autoencoding
    if [[ -n $mirror ]]; then
      both_views generic-recipe autoencoding
      encoder_dir=models/midlevel
      both_views midlevel normal reshading
    fi
    for seed in 1 2 3; do
      for fraction in 0.1 0.25 0.5 1; do
        for run in "${lowdata_runs[@]}"; do
          IFS=: read -r stem feature_set <<<"$run"
          model="final-lowdata-$tag$stem-$fraction-seed$seed"
          options=(--seed "$seed" --mask-side "$mask_side")
          [[ $stem == generic ]] && options+=(--channels 8)  # one encoder's 8 channels, as main
          [[ $stem == scratch-b2 ]] && options+=(--rgb-blocks 2)  # the normal encoder's blocks
          mirror_train=() mirror_eval=()
          if [[ -n $mirror ]]; then
            read -r -a mirror_train <<<"$(mirror_options "$feature_set" train)"
            read -r -a mirror_eval <<<"$(mirror_options "$feature_set" final)"
          fi
          stage1 "$model" "$feature_set" "$fraction" "${options[@]}" "${mirror_train[@]}"
          score_stage1 "$model" "$feature_set" final "$data/final/pix3d.json" final \
            "${mirror_eval[@]}"
        done
      done
    done
    ;;
  walk)
    data=$(dirname "$2") sets=("$(basename "$2")")
    shipped_and_baselines walk
    ;;
  final)  # [NAME POSE_DIR ENCODER_DIR]: another pose model and its encoders beside the shipped
    bash scripts/make_datasets.sh "$data" final final-transfer >/dev/null
    for set in final final-transfer; do
      sets=("$set")
      shipped_and_baselines "$set" "${@:2}"
    done
    ;;
  grids)
    for bins in 5:3 13:7; do
      azimuth=${bins%%:*} elevation=${bins##*:}
      grid="a${azimuth}e${elevation}"
      caches --azimuth-bins "$azimuth" --elevation-bins "$elevation"
      stage1 "midlevel-$grid" midlevel 1 --azimuth-bins "$azimuth" --elevation-bins "$elevation"
      stage2 "midlevel-$grid" midlevel
      evaluate "midlevel-$grid" midlevel
    done
    ;;
  seeds)
    seeds=("${@:2}")
    ((${#seeds[@]})) || seeds=(2 3)
    for seed in "${seeds[@]}"; do
      for fraction in 0.1 0.25 0.5 1; do
        stage1 "midlevel-$fraction-seed$seed" midlevel "$fraction" --seed "$seed"
        evaluate "midlevel-$fraction-seed$seed" midlevel
        stage1 "scratch-$fraction-seed$seed" rgb "$fraction" --seed "$seed"
        evaluate "scratch-$fraction-seed$seed" rgb
      done
    done
    ;;
  paper)
    caches
    features midlevel normal reshading
    stage1 paper midlevel 1 --variant paper
    stage2 paper midlevel --variant paper
    evaluate paper midlevel
    ;;
  mirror)
    bash scripts/make_datasets.sh "$data" final final-transfer >/dev/null
    for set in heldout final final-transfer; do
      sets=("$set")
      caches
      both_views midlevel normal reshading
      eval_both_views "$set" "shipped-VIEW.$set" models/pose --cache "$(cache_of "$set")"
    done
    ;;
  augment)
    # Chosen on heldout only; the final sets are for the chosen model (`final`, `mirror`).
    sets=(train heldout)
    both_views midlevel normal reshading
    for seed in 1 2 3; do
      for run in plain augmented; do
        model="augment-$run-seed$seed"
        options=(--seed "$seed" --mask-side 32)
        [[ $run == augmented ]] &&
          options+=(--mirror-features "$out/train.midlevel-mirror.features")
        stage1 "$model" midlevel 1 "${options[@]}"
        eval_both_views heldout "$model.heldout-VIEW" "$out/$model"
      done
    done
    ;;
  spread)
    model="${2:-models/pose}"
    seeds=("${@:3}")
    [[ ${#seeds[@]} -gt 0 ]] || seeds=(41 42 43 44 45 46 47)
    tag=$(basename "$model")
    for seed in "${seeds[@]}"; do
      set="spread-$seed"
      bash scripts/make_datasets.sh "$data" "$set" >/dev/null
      sets=("$set")
      both_views midlevel normal reshading
      eval_both_views "$set" "$tag-VIEW.$set" "$model"
    done
    /usr/bin/python3 - "$out/eval" "$tag" "${seeds[@]}" <<'PY'
import json, statistics, sys
folder, tag, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
rows = [json.load(open(f"{folder}/{tag}-mirrored.spread-{s}.json"))["stage1"] for s in seeds]
print(f"| {tag}, stage 1 served | " + " | ".join(seeds) + " | mean | range |")
print("|---" * (len(seeds) + 3) + "|")
for key in ("azimuth", "elevation"):
    values = [100 * r[key] for r in rows]
    print(f"| {key} | " + " | ".join(f"{v:.2f}" for v in values) +
          f" | {statistics.mean(values):.2f} | {max(values) - min(values):.2f} |")
PY
    ;;
  looks)
    # The transfer gap split into the active-vision look and its scene: each half alone on
    # the held-out catalogs, beside the Pix3D look and the whole domain; each on every image,
    # then on the images whose target is neither truncated nor occluded (its `clean` split,
    # $out/SET.clean.json). `choice` holds the sets choices are made on, `final` the reported
    # ones; `scene` splits the scene into its parts (cameras, clutter, masks) on the choice side.
    group="${2:-choice}"
    model="${3:-models/pose}"
    case "$group" in
      choice) group_sets=(heldout transfer-look transfer-scene transfer) ;;
      final) group_sets=(final final-look final-scene final-transfer) ;;
      scene) group_sets=(heldout transfer-cameras transfer-clutter transfer-masks transfer-scene) ;;
      *) echo "looks: choice, final or scene, not '$group'" >&2; exit 2 ;;
    esac
    tag=$(basename "$model")
    bash scripts/make_datasets.sh "$data" "${group_sets[@]}" >/dev/null
    for set in "${group_sets[@]}"; do
      sets=("$set")
      caches
      both_views midlevel normal reshading
      eval_both_views "$set" "$tag-VIEW.$set" "$model" --cache "$(cache_of "$set")"
      [[ -f "$out/$set.clean.json" ]] || /usr/bin/python3 - "$data/$set/pix3d.json" \
        "$out/$set.clean.json" <<'PY'
import json, sys
records = json.load(open(sys.argv[1]))
json.dump([r for r in records if not r["truncated"] and not r["occluded"]], open(sys.argv[2], "w"))
PY
      eval_both_views "$set" "$tag-VIEW-clean.$set" "$model" --cache "$(cache_of "$set")" \
        --annotations "$out/$set.clean.json"
    done
    /usr/bin/python3 - "$out/eval" "$tag" "${group_sets[@]}" <<'PY'
import json, sys
folder, tag, sets = sys.argv[1], sys.argv[2], sys.argv[3:]
figures = [("retrieval", "azimuth"), ("stage1", "azimuth"), ("stage1", "elevation"),
           ("two_stage", "azimuth"), ("stage1", "mean_azimuth"), ("two_stage", "mean_azimuth")]
print(f"| {tag}, served | images | " + " | ".join(f"{m} {k}" for m, k in figures) + " |")
print("|---" * (len(figures) + 2) + "|")
for split, label in (("", "every image"), ("-clean", "neither truncated nor occluded")):
    rows = {s: json.load(open(f"{folder}/{tag}-mirrored{split}.{s}.json")) for s in sets}
    base = rows[sets[0]]
    for s in sets:
        cells = []
        for method, key in figures:
            if method not in rows[s]:  # a model with no stage 2
                cells.append("–")
                continue
            value = 100 * rows[s][method][key]
            gap = value - 100 * base[method][key]
            cells.append(f"{value:.2f}" + ("" if s == sets[0] else f" ({gap:+.1f})"))
        print(f"| {s}, {label} | {rows[s]['stage1']['samples']} | " + " | ".join(cells) + " |")
PY
    ;;
  pairs)
    # Stage 1 by the shipped recipe (mask at 32, mirror augmentation, scored mirrored) on the
    # shipped pair and on normal + depth (the ablation's best partner for azimuth), seeds 1 2 3,
    # on every image of heldout, where choices are made.
    sets=(train heldout)
    both_views midlevel normal reshading
    both_views normal-depth normal depth
    for seed in 1 2 3; do
      for pair in midlevel normal-depth; do
        shipped_recipe "pairs-$pair-seed$seed" "$pair" "$seed" heldout
      done
    done
    /usr/bin/python3 - "$out/eval" <<'PY'
import json, statistics, sys
folder = sys.argv[1]
print("| stage 1, shipped recipe, `heldout` (seed 1 / 2 / 3; mean) | all-sample azimuth | elevation | mean azimuth |")
print("|---|---|---|---|")
for pair in ("midlevel", "normal-depth"):
    runs = [json.load(open(f"{folder}/pairs-{pair}-seed{seed}.heldout.json"))["stage1"] for seed in (1, 2, 3)]
    cells = []
    for key in ("azimuth", "elevation", "mean_azimuth"):
        values = [100 * run[key] for run in runs]
        cells.append(" / ".join(f"{v:.2f}" for v in values) + f"; {statistics.mean(values):.2f}")
    print(f"| {pair} | " + " | ".join(cells) + " |")
PY
    ;;
  transfer-baselines)
    # The paper's transfer claim with the shipped recipe: the 100 % stage 1s of `final-lowdata 32
    # mirror` (mid-level, generic, scratch RGB without and with blocks; seeds 1 2 3), no
    # fine-tuning, served on the active-vision look alone and on the whole domain, beside `final`.
    for set in final-look final-transfer; do
      bash scripts/make_datasets.sh "$data" "$set" >/dev/null
      sets=("$set")
      encoder_dir=models/midlevel
      both_views midlevel normal reshading
      encoder_dir=$out/generic-recipe
      both_views generic-recipe autoencoding
      for seed in 1 2 3; do
        for run in "${lowdata_runs[@]}"; do
          IFS=: read -r stem feature_set <<<"$run"
          model="final-lowdata-mask32-mirror-$stem-1-seed$seed"
          [[ -f "$out/$model/stage1.json" ]] ||
            { echo "transfer-baselines: run final-lowdata 32 mirror first" >&2; exit 2; }
          read -r -a mirror_eval <<<"$(mirror_options "$feature_set" "$set")"
          score_stage1 "$model" "$feature_set" "$set" "$data/$set/pix3d.json" "$set" \
            "${mirror_eval[@]}"
        done
      done
    done
    /usr/bin/python3 - "$out/eval" "${lowdata_runs[@]%%:*}" <<'PY'
import json, statistics, sys
folder, stems = sys.argv[1], sys.argv[2:]
sets = ("final", "final-look", "final-transfer")
print("| stage 1, shipped recipe, 100 % (azimuth; mean, then seed 1 / 2 / 3) | " +
      " | ".join(f"`{s}`" for s in sets) + " |")
print("|---" * (len(sets) + 1) + "|")
for stem in stems:
    cells = []
    for s in sets:
        values = [100 * json.load(open(f"{folder}/final-lowdata-mask32-mirror-{stem}-1-seed{seed}.{s}.json"))
                  ["stage1"]["azimuth"] for seed in (1, 2, 3)]
        cells.append(f"{statistics.mean(values):.2f} (" + " / ".join(f"{v:.2f}" for v in values) + ")")
    print(f"| {stem} | " + " | ".join(cells) + " |")
PY
    ;;
  scene-trained)
    # A diagnostic, not a recipe (the paper's transfer trains on the Pix3D domain only, and so
    # does what ships): stage 1 by the shipped recipe (mask at 32, mirrored, seed 1) trained on
    # the tuning catalogs in the active-vision scene (`train-scene`), then `looks choice` with
    # it: can a stage 1 learn the scene, or is what it loses not in the masks and pictures?
    bash scripts/make_datasets.sh "$data" train-scene >/dev/null
    sets=(train-scene)
    both_views midlevel normal reshading
    model=$out/scene-trained
    [[ -f "$model/stage1.json" ]] ||
      /usr/bin/time -f '%e s, %M KiB peak' -o "$model.stage1.time" \
        $dmask train --stage 1 --dataset "$data/train-scene" \
        --annotations "$data/train-scene/splits/pix3d_s2_train.json" \
        --features "$out/train-scene.midlevel.features" \
        --mirror-features "$out/train-scene.midlevel-mirror.features" --mask-side 32 --seed 1 \
        --jobs 2 --out "$model" --json >"$model.stage1.json"
    exec bash "$0" looks choice "$model"
    ;;
  camera-encoder)
    # A diagnostic, nothing ships from it: is the encoders' share of the cameras' cost (see
    # oracle-transfer) the cameras they were trained on? A normal encoder by the shipped recipe
    # (its options, the same 7 500 crops and 30 epochs) on every other record of `train`'s s1
    # train split and on `train-cameras`' (the active-vision cameras, tuning catalogs), beside
    # the shipped re-shading; stage 1 by the shipped recipe (mask at 32, mirrored) seeds 1 2 3
    # on its features and on the shipped ones (the pairs mode's), scored mirrored on the sets
    # choices are made on.
    bash scripts/make_datasets.sh "$data" train-cameras "${encoder_choice[@]}" >/dev/null
    dir=$out/camera-encoder
    root=$dir/root
    s1_train_root "$root" train:2 train-cameras:1
    train_encoder "$dir/normal.pt" normal --dataset "$root" --annotations "$root/pix3d.json" \
      $(shipped_options normal)
    against_shipped_normals "$dir" camera-encoder "normals half on the active-vision cameras"
    ;;
  wide-encoder)
    # Is the normal encoder too small for the farther, lower objects (see oracle-transfer and
    # camera-encoder)? A normal encoder by the shipped recipe (its options, crops and 30
    # epochs) with WIDTH channels in its first layer (default 48; the shipped 32), beside the
    # shipped re-shading; stage 1 by the shipped recipe seeds 1 2 3 on its features, scored
    # mirrored on the sets choices are made on, beside the shipped encoders' (the pairs mode's).
    width=${2:-48}
    bash scripts/make_datasets.sh "$data" "${encoder_choice[@]}" >/dev/null
    dir=$out/wide-encoder-$width
    mkdir -p "$dir"
    train_encoder "$dir/normal.pt" normal --dataset "$data/train" \
      --annotations "$data/train/splits/pix3d_s1_train.json" $(shipped_options normal) \
      --width "$width"
    against_shipped_normals "$dir" "wide-$width" "normals $width channels wide"
    ;;
  more-data)
    # Do more images of the same shapes make better normals for pose? The normal encoder by the
    # shipped recipe on twice its crops: `train`'s s1 train split and `train-more`'s (a second
    # draw of the tuning catalogs in the Pix3D look), beside the shipped re-shading; first for
    # 15 epochs (the shipped encoder's 30 epochs' steps), then continued to 30 (its epochs).
    # Stage 1 by the shipped recipe seeds 1 2 3 on each, scored mirrored on the sets choices are
    # made on, beside the shipped encoders' (the pairs mode's), and beside half the crops.
    bash scripts/make_datasets.sh "$data" train-more "${encoder_choice[@]}" >/dev/null
    run=$out/more-data
    s1_train_root "$run/root" train:1 train-more:1
    for epochs in 15 30; do
      dir=$out/more-data-$epochs
      if [[ ! -f "$dir/normal.pt.json" ]]; then
        # The longer run goes on from the shorter's checkpoint (train-midlevel refuses one
        # already past EPOCHS).
        rm -f "$run/normal.pt.json"
        train_encoder "$run/normal.pt" normal --dataset "$run/root" \
          --annotations "$run/root/pix3d.json" $(shipped_options normal) --epochs "$epochs"
        mkdir -p "$dir"
        cp "$run/normal.time" "$run/normal.train.json" "$run/normal.pt" "$run/normal.pt.decoder" \
          "$dir/"
        cp "$run/normal.pt.json" "$dir/"  # last: the step is done
      fi
      against_shipped_normals "$dir" "more-data-$epochs" "normals on twice the crops, $epochs epochs"
    done
    # For the slope: half the shipped crops (every other record of train's), the recipe's epochs.
    dir=$out/half-data
    s1_train_root "$dir/root" train:2
    train_encoder "$dir/normal.pt" normal --dataset "$dir/root" --annotations "$dir/root/pix3d.json" \
      $(shipped_options normal)
    against_shipped_normals "$dir" half-data "normals on half the crops, 30 epochs"
    encoder_table "${encoder_choice[@]}" -- "half-data:normals on half the crops, 30 epochs" \
      "midlevel:shipped encoders" \
      "more-data-15:normals on twice the crops, 15 epochs (equal steps)" \
      "more-data-30:normals on twice the crops, 30 epochs (equal epochs)"
    ;;
  photo-walls)
    # Do real photographs behind the objects make normals that read pose better? The normal
    # encoder by the shipped recipe (its options, crops and 30 epochs) on `train-photos`' s1
    # train split: `train`'s crops but with photographs on half the images' walls (the same
    # targets), beside the shipped re-shading; stage 1 by the shipped recipe seeds 1 2 3 on its
    # features (of `train` as it is), scored mirrored on the sets choices are made on, beside the
    # shipped encoders' (the pairs mode's).
    bash scripts/make_datasets.sh "$data" train-photos "${encoder_choice[@]}" >/dev/null
    dir=$out/photo-walls
    mkdir -p "$dir"
    # `train-photos` is `train` but for its walls: the same targets, byte for byte.
    [[ -f "$dir/same-targets.json" ]] || /usr/bin/python3 - "$data" "$dir/same-targets.json" <<'PY'
import filecmp, json, sys
data, out = sys.argv[1], sys.argv[2]
records = json.load(open(f"{data}/train/pix3d.json"))
same = lambda field, r: filecmp.cmp(f"{data}/train/{r[field]}", f"{data}/train-photos/{r[field]}",
                                    shallow=False)
fields = ("mask", "amodal_mask", "predicted_mask", "normal", "reshading", "depth")
summary = {"records": len(records),
           "same_annotations": all(
               filecmp.cmp(f"{data}/train/{name}", f"{data}/train-photos/{name}", shallow=False)
               for name in ["pix3d.json"] + [f"splits/pix3d_{s}_{part}.json" for s in ("s1", "s2")
                                             for part in ("train", "test")]),
           "same_targets": sum(all(same(f, r) for f in fields) for r in records),
           "other_photographs": sum(not same("img", r) for r in records)}
json.dump(summary, open(out, "w"))
PY
    cat "$dir/same-targets.json" && echo
    train_encoder "$dir/normal.pt" normal --dataset "$data/train-photos" \
      --annotations "$data/train-photos/splits/pix3d_s1_train.json" $(shipped_options normal)
    against_shipped_normals "$dir" photo-walls "normals trained with photographs on half the walls"
    ;;
  resolution)
    # How much of the transfer gap is the synthetic photographs' resolution? The datasets are
    # 256 pixels across, and the active-vision cameras stand farther away, so their crops are cut
    # from fewer pixels (the real Active Vision Dataset is 1920 x 1080). The shipped model served
    # (mirrored) on the choice sets as made and on the same sets at 512 (the same seeds and
    # options), on every image and on the images whose crop side in the photograph (1.15 x the
    # box's larger side) falls in each of four bands.
    res_sets=(heldout transfer-cameras transfer heldout-512 transfer-cameras-512 transfer-512)
    bands=(0:96 96:144 144:192 192:100000)
    bash scripts/make_datasets.sh "$data" "${res_sets[@]}" >/dev/null
    for set in "${res_sets[@]}"; do
      sets=("$set")
      caches
      both_views midlevel normal reshading
      eval_both_views "$set" "models-VIEW.$set" models/pose --cache "$(cache_of "$set")"
      # The crop sides (the object crop's margin, midlevel/object_crop.h: 1.15 x the box's
      # larger side): their spread in SET.crop-sides.json, each band's records in
      # SET.crop-BAND.json.
      [[ -f "$out/$set.crop-sides.json" ]] || /usr/bin/python3 - "$data/$set/pix3d.json" \
        "$out/$set" "${bands[@]}" <<'PY'
import json, sys
records, prefix, bands = json.load(open(sys.argv[1])), sys.argv[2], sys.argv[3:]
side = lambda record: 1.15 * max(record["bbox"][2] - record["bbox"][0],
                                 record["bbox"][3] - record["bbox"][1])
for band in bands:
    low, high = map(float, band.split(":"))
    json.dump([r for r in records if low <= side(r) < high], open(f"{prefix}.crop-{band}.json", "w"))
sides = sorted(map(side, records))
spread = {f"p{p}": sides[len(sides) * p // 100] for p in (10, 25, 50, 75)}
spread.update({f"under_{n}": sum(x < n for x in sides) / len(sides) for n in (64, 128)})
json.dump(spread, open(f"{prefix}.crop-sides.json", "w"))
PY
      for band in "${bands[@]}"; do
        eval_both_views "$set" "models-VIEW-crop-$band.$set" models/pose \
          --cache "$(cache_of "$set")" --annotations "$out/$set.crop-$band.json"
      done
    done
    /usr/bin/python3 - "$out" "$data" "${bands[*]}" "${res_sets[@]}" <<'PY'
import json, sys
out, data, bands, sets = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[4:]
# Are the 512 sets the same scenes? Per record: the same target, its box's width ratio, and
# for the same targets the largest rotation entry's difference.
print("| set | records | the same target as at 256 | median box width ratio | rotations off by over 0.01 |")
print("|---" * 5 + "|")
for s in (s for s in sets if s.endswith("-512")):
    pairs = list(zip(json.load(open(f"{data}/{s[:-4]}/pix3d.json")),
                     json.load(open(f"{data}/{s}/pix3d.json"))))
    same = [(a, b) for a, b in pairs if a["model"] == b["model"]]
    width = lambda r: r["bbox"][2] - r["bbox"][0]
    ratios = sorted(width(b) / width(a) for a, b in pairs)
    entries = lambda r: [x for row in r["rot_mat"] for x in row]
    off = sum(max(abs(x - y) for x, y in zip(entries(a), entries(b))) > 0.01 for a, b in same)
    print(f"| `{s}` | {len(pairs)} | {len(same)} | {ratios[len(ratios) // 2]:.2f} | {off} |")
print()
print("| set | crop side p10 | p25 | median | p75 | crops under 64 px | under 128 px |")
print("|---" * 7 + "|")
for s in sets:
    c = json.load(open(f"{out}/{s}.crop-sides.json"))
    print(f"| `{s}` | " + " | ".join(f"{c[k]:.0f}" for k in ("p10", "p25", "p50", "p75")) +
          f" | {100 * c['under_64']:.1f} % | {100 * c['under_128']:.1f} % |")
def read(name):
    return json.load(open(f"{out}/eval/models-mirrored{name}.json"))
heads = ["every image"] + [f"crop {b.replace(':', '–').replace('–100000', '+')} px"
                           for b in bands]
for method, key in (("stage1", "azimuth"), ("two_stage", "azimuth"), ("retrieval", "azimuth"),
                    ("stage1", "elevation")):
    print(f"\n| shipped, served: {method} {key} (images) | " + " | ".join(heads) + " |")
    print("|---" * (len(heads) + 1) + "|")
    for s in sets:
        cells = []
        for name in [f".{s}"] + [f"-crop-{b}.{s}" for b in bands]:
            row = read(name)
            n = row["stage1"]["samples"]
            cells.append(f"{100 * row[method][key]:.2f} ({n})" if n else "–")
        print(f"| `{s}` | " + " | ".join(cells) + " |")
PY
    ;;
  oracle-transfer)
    # How much of the transfer gap perfect proxy maps would leave: stage 1 (mask at 32, seeds
    # 1 2 3, no mirroring) trained on `train`'s true normals and re-shading (the encoders'
    # targets, cropped and pooled as their features are: bench/oracle_features.cc) and scored
    # on the true maps of the Pix3D scene, each part of the active-vision scene, the scene and
    # the whole domain, beside the shipped model plain and served (`looks scene` and `looks
    # final` make those): what is left of each gap when the encoders are perfect is the
    # scene's own difficulty.
    sets=(train heldout transfer-cameras transfer-clutter transfer-masks transfer-scene transfer
          final final-scene final-transfer)
    bash scripts/make_datasets.sh "$data" "${sets[@]}" >/dev/null
    for set in "${sets[@]}"; do
      [[ -f "$out/$set.oracle-nr.features" ]] ||
        build/bench/dmask_oracle_features --dataset "$data/$set" --task normal --task reshading \
          --out "$out/$set.oracle-nr.features" >/dev/null
    done
    for seed in 1 2 3; do
      stage1 "oracle-nr-seed$seed" oracle-nr 1 --channels 4 --mask-side 32 --seed "$seed"
      for set in "${sets[@]:1}"; do
        score_stage1 "oracle-nr-seed$seed" oracle-nr "$set" "$data/$set/pix3d.json" "$set"
      done
    done
    /usr/bin/python3 - "$out/eval" "${sets[@]:1}" <<'PY'
import json, os, statistics, sys
folder, sets = sys.argv[1], sys.argv[2:]
def azimuth(name):
    path = f"{folder}/{name}.json"
    return 100 * json.load(open(path))["stage1"]["azimuth"] if os.path.exists(path) else None
print("| stage 1 azimuth (gap to the Pix3D scene) | true maps: seed 1 / 2 / 3 | true maps, mean |"
      " shipped, plain | shipped, served |")
print("|---|---|---|---|---|")
rows = {}
for s in sets:
    oracle = [azimuth(f"oracle-nr-seed{seed}.{s}") for seed in (1, 2, 3)]
    rows[s] = (statistics.mean(oracle), azimuth(f"pose-plain.{s}"), azimuth(f"pose-mirrored.{s}"))
    base = rows["final" if s.startswith("final") else "heldout"]
    def cell(value, reference):
        if value is None:
            return "–"
        return f"{value:.2f}" + ("" if s in ("heldout", "final") else f" ({value - reference:+.1f})")
    print(f"| `{s}` | " + " / ".join(f"{v:.2f}" for v in oracle) + " | " +
          " | ".join(cell(v, b) for v, b in zip(rows[s], base)) + " |")
PY
    ;;
  summary) /usr/bin/python3 bench/pose_summary.py "$out" ;;
  *)
    echo "usage: bench/run_pose_bench.sh main|lowdata|transfer|baselines|walk DIR|final|final-lowdata|ablation|candidate|catalog-out|grids|seeds|paper|mirror|augment|spread|looks|scene-trained|transfer-baselines|pairs|oracle-transfer|camera-encoder|wide-encoder [WIDTH]|more-data|photo-walls|resolution|summary" >&2
    exit 2
    ;;
esac
