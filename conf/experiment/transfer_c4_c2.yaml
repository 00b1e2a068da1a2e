# @package _global_
# Section 6: transfer learning -- C2 trained from C4's weights vs from scratch. Two steps (the second needs the
# first's checkpoint):
#   1. python train.py -m experiment=transfer_c4_c2 case=c4    # trains C4 once -> multirun/transfer_c4_c2_<scale>/source/0
#   2. python train.py -m experiment=transfer_c4_c2            # C2: transfer.init=scratch,c4 x seeds
# Add scale=paper to both for the paper's setting. Step 2 reads transfer.source_ckpt (default: step 1's
# last.ckpt); point it elsewhere with transfer.source_ckpt=<path>. summary.csv compares train_time_s and the
# errors of the two arms (figures/sensitivity.png: x = transfer.init).
defaults:
  - override /case: c2

scale: smoke            # smoke | paper
transfer:
  init: scratch         # scratch | c4
  source_dir: multirun/transfer_c4_c2_${scale}/source
  source_ckpt: ${.source_dir}/0/checkpoints/last.ckpt
  inits:
    scratch: null
    c4: ${transfer.source_ckpt}
  # per case of the command: step 1 (case=c4) trains one source run, step 2 (case=c2) both arms x seeds
  arms: {c4: scratch, c2: "scratch,c4"}
  seeds:
    c4: "0"
    c2: {paper: "0,1,2", smoke: "0"}
  sweep_dirs:
    c4: ${transfer.source_dir}
    c2: multirun/transfer_c4_c2_${scale}/${now:%Y-%m-%d_%H-%M-%S}
init_from: ${transfer.inits.${transfer.init}}
# the sweep folder (conf/hydra/default.yaml reads it)
sweep_dir: ${transfer.sweep_dirs.${case.name}}
hydra:
  sweeper:
    params:
      +experiment/scale/transfer_c4_c2: ${scale}
      transfer.init: ${transfer.arms.${case.name}}
      seed: ${oc.select:transfer.seeds.${case.name}.${scale},${transfer.seeds.c4}}
