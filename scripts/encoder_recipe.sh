# The recipe of dmask's own mid-level encoders, in one place. Sourced by
# scripts/train_encoders.sh, which trains models/midlevel with it, and by
# bench/run_pose_bench.sh, which trains variants of it to choose from
# (bench/RESULTS.md, "Encoders that carry pose").

# Every encoder's `dmask train-midlevel` starts with these options (later ones win)...
encoder_options=(--epochs 10 --seed 1 --jobs 2)

# ...and a shipped encoder adds its own (printed, space-separated). Normals have two dilated
# residual blocks and 30 epochs: each carried more pose on the choice split across catalogs;
# re-shading with blocks carried less; the other tasks were not tried with them.
shipped_options() {  # TASK
  case "$1" in
    normal) echo --blocks 2 --epochs 30 ;;
  esac
}
